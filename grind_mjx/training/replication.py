"""brax's end-of-training replication check, made on the host instead of in a compiled program.

brax's `ppo.train` ends with `brax.training.pmap.assert_is_replicated(training_state)`: a
pmap that sums every array of the training state on each device and compares the sums across
devices with `pmin` / `pmax`. On XLA's CPU backend that small program took 40-45 s to
compile at the end of a run (the sum of each 128 x 128 weight beside the collectives compiles
for about 7 s), and a warm run of the small smoke training was seen compiling it again.
`host_replication_check` makes the same assertion, more strictly and without compiling: every
local device's copy of every array is bit-identical to device 0's, and with several
processes, every process holds the same fingerprints.
"""

from __future__ import annotations

import contextlib
import zlib
from typing import Any, Iterator

import numpy as np


def assert_replicated_on_host(tree: Any, debug: Any = None) -> None:
    """Raises AssertionError unless every array of `tree` (each a pmapped array, one copy per
    local device along its leading axis) holds the same bits on every device, and with
    several processes the same on every process. `debug` is brax's message argument."""
    import jax

    fingerprints = []
    for i, leaf in enumerate(jax.tree_util.tree_leaves(tree)):
        copies = [np.asarray(shard.data) for shard in leaf.addressable_shards]
        first = copies[0].tobytes()
        if any(c.tobytes() != first for c in copies[1:]):
            raise AssertionError(f"array {i} of the training state differs between this "
                                 f"process's devices{'' if debug is None else f': {debug}'}")
        fingerprints.append(zlib.crc32(first))
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.assert_equal(np.asarray(fingerprints, np.uint32),
                                     "the training state differs between processes")


@contextlib.contextmanager
def host_replication_check() -> Iterator[None]:
    """Within the block, brax's `assert_is_replicated` is `assert_replicated_on_host`."""
    from brax.training import pmap as brax_pmap

    original = brax_pmap.assert_is_replicated
    brax_pmap.assert_is_replicated = assert_replicated_on_host
    try:
        yield
    finally:
        brax_pmap.assert_is_replicated = original
