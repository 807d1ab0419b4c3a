"""A batch of episodes split over the process's devices equals the same batch on one device.

The suite's own process has one XLA device, so the split runs in a child with two (as
train.py and evaluate.py's MJX child run). The training tests run the real rollout this way:
their summaries come from it.
"""

import os
import subprocess
import sys

import pytest

from conftest import ROOT

CHILD = r"""
from grind_mjx import runtime
runtime.split_cpu_into_devices(2)
import jax, jax.numpy as jnp, numpy as np
from grind_mjx.mjx.batching import over_local_devices_batched

assert jax.local_device_count() == 2

def per_episode(x, key, shared):
    noise = jax.random.normal(key, (3,))
    return {"y": jnp.sin(x["a"]) * shared + noise, "n": x["b"] * 2}

split = over_local_devices_batched(jax.vmap(per_episode, in_axes=(0, 0, None)),
                                   in_axes=(0, 0, None))
whole = jax.jit(jax.vmap(per_episode, in_axes=(0, 0, None)))
for size in (1, 4, 5):
    x = {"a": np.arange(size * 3, dtype=np.float32).reshape(size, 3),
         "b": np.arange(size, dtype=np.int32)}
    keys = jax.random.split(jax.random.PRNGKey(size), size)
    got, want = split(x, keys, 1.5), whole(x, keys, 1.5)
    for k in want:
        assert got[k].shape == want[k].shape, (size, k, got[k].shape)
        np.testing.assert_allclose(np.asarray(got[k]), np.asarray(want[k]), rtol=1e-6)
try:
    split({"a": np.zeros((3, 3), np.float32), "b": np.zeros(2, np.int32)},
          jax.random.split(jax.random.PRNGKey(0), 3), 1.0)
except ValueError as exc:
    assert "batch size" in str(exc), exc
else:
    raise AssertionError("mismatched batch sizes were accepted")
print("ok")
"""


def test_split_over_two_devices_equals_one_batch():
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", CHILD], env={**env, "PYTHONPATH": ROOT},
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stdout + out.stderr


def test_in_axes_other_than_0_or_none_are_refused():
    from grind_mjx.mjx.batching import over_local_devices_batched

    with pytest.raises(ValueError, match="in_axes"):
        over_local_devices_batched(lambda x: x, in_axes=(1,))
