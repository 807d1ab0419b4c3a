"""The end-of-training replication check made on the host (`training.replication`): it passes
what brax's compiled check passes, fails what it fails and more, and stands in for it only
while a run trains.

The suite's own process has one XLA device, so the checks on two run in a child (as
tests/test_batching.py's do)."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT

CHILD = r"""
from grind_mjx import runtime
runtime.split_cpu_into_devices(2)
import jax, numpy as np
from brax.training import pmap as brax_pmap
from grind_mjx.training.replication import assert_replicated_on_host

assert jax.local_device_count() == 2
rng = np.random.default_rng(0)
state = {"w": rng.standard_normal((8, 4)).astype(np.float32), "count": np.uint32(7),
         "steps": np.zeros((), np.float32)}


def on_devices(copies):
    # one copy of the state per local device along the leading axis, as brax holds it
    return jax.pmap(lambda x: x)(jax.tree_util.tree_map(lambda *x: np.stack(x), *copies))


def fails(check, tree):
    try:
        check(tree)
    except AssertionError as exc:
        return str(exc) or True
    return False


def bumped(w):
    out = np.array(w)
    out[3, 1] += 1e-3
    return out


same = on_devices([state, state])
assert not fails(brax_pmap.assert_is_replicated, same)
assert not fails(assert_replicated_on_host, same)
for name, change in (("w", bumped), ("count", lambda c: np.uint32(c + 1))):
    differs = on_devices([state, {**state, name: change(state[name])}])
    assert fails(brax_pmap.assert_is_replicated, differs), name
    assert "differs between this process's devices" in fails(assert_replicated_on_host, differs)
# -0.0 and 0.0 sum alike, so brax's fingerprint misses the difference; the bits do not
signed = on_devices([state, {**state, "steps": np.float32(-0.0)}])
assert not fails(brax_pmap.assert_is_replicated, signed)
assert fails(assert_replicated_on_host, signed)
print("checked")
"""


def test_the_host_check_passes_and_fails_what_brax_check_does_on_two_devices():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": ROOT}, timeout=300)
    assert out.returncode == 0 and "checked" in out.stdout, out.stdout + out.stderr


def test_the_host_check_stands_in_only_within_the_block():
    from brax.training import pmap as brax_pmap

    from grind_mjx.training.replication import assert_replicated_on_host, host_replication_check

    original = brax_pmap.assert_is_replicated
    with host_replication_check():
        assert brax_pmap.assert_is_replicated is assert_replicated_on_host
    assert brax_pmap.assert_is_replicated is original
    with pytest.raises(RuntimeError), host_replication_check():
        raise RuntimeError("a failed run")
    assert brax_pmap.assert_is_replicated is original
