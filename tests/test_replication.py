"""The end-of-training replication check made on the host (`training.replication`): it passes
what brax's compiled check passes, fails what it fails, and stands in for it only while a run
trains."""

from grind_mjx import runtime

runtime.split_cpu_into_devices(2)  # before JAX starts: the suite's two CPU devices

import jax  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from brax.training import pmap as brax_pmap  # noqa: E402

from grind_mjx.training.replication import (assert_replicated_on_host,  # noqa: E402
                                            host_replication_check)

assert jax.local_device_count() == 2


def state_like(rng):
    """A small training-state-like tree: weights, a normaliser count, a step."""
    return {"w": rng.standard_normal((8, 4)).astype(np.float32),
            "count": np.uint32(7), "steps": np.zeros((), np.float32)}


def on_devices(copies):
    """One pmapped tree from one copy of `tree` per local device, as brax holds its state."""
    return jax.pmap(lambda x: x)(jax.tree_util.tree_map(lambda *x: np.stack(x), *copies))


def replicated(tree):
    return on_devices([tree, tree])


def with_device_1_changed(tree, name, change):
    """`tree` on both devices, but array `name` on device 1 changed by `change`."""
    return on_devices([tree, {**tree, name: change(tree[name])}])


def test_a_replicated_state_passes_both_checks():
    tree = replicated(state_like(np.random.default_rng(0)))
    brax_pmap.assert_is_replicated(tree)
    assert_replicated_on_host(tree)


@pytest.mark.parametrize("name, change", [
    ("w", lambda w: _bumped(w)),
    ("count", lambda c: np.uint32(c + 1)),
])
def test_a_copy_that_differs_fails_both_checks(name, change):
    tree = with_device_1_changed(state_like(np.random.default_rng(1)), name, change)
    with pytest.raises(AssertionError):
        brax_pmap.assert_is_replicated(tree)
    with pytest.raises(AssertionError, match="differs between this process's devices"):
        assert_replicated_on_host(tree)


def _bumped(w):
    out = np.array(w)
    out[3, 1] += 1e-3
    return out


def test_a_sign_of_zero_is_a_difference_the_host_check_sees():
    """-0.0 and 0.0 have the same sum, so brax's fingerprint misses it; the host check
    compares bits."""
    tree = with_device_1_changed(state_like(np.random.default_rng(2)), "steps",
                                 lambda s: np.float32(-0.0))
    brax_pmap.assert_is_replicated(tree)
    with pytest.raises(AssertionError):
        assert_replicated_on_host(tree)


def test_the_host_check_stands_in_only_within_the_block():
    original = brax_pmap.assert_is_replicated
    with host_replication_check():
        assert brax_pmap.assert_is_replicated is assert_replicated_on_host
    assert brax_pmap.assert_is_replicated is original
    with pytest.raises(RuntimeError), host_replication_check():
        raise RuntimeError("a failed run")
    assert brax_pmap.assert_is_replicated is original
