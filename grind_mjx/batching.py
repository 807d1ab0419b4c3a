"""One batch of episodes spread over this process's devices.

On a CPU, `grind_mjx.split_cpu_into_devices` exposes the cores as XLA devices, and one MJX
batch runs on one of them only. Training already runs on all of them (brax's pmap); the
evaluation rollouts use this, so that a validation or a summary runs on every core too.
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import numpy as np


def pad_batch(x, size: int) -> np.ndarray:
    """(E, ...) -> (size, ...) numpy, the last row repeated (size >= E >= 1): a batch filled up
    to a compiled program's shape, whose extra results the caller drops."""
    x = np.asarray(x)
    return np.concatenate([x, np.repeat(x[-1:], size - len(x), axis=0)]) if size > len(x) else x


def over_local_devices(per_episode: Callable, in_axes: Sequence[int | None]) -> Callable:
    """`batched(*args)`: `per_episode` vmapped over a leading batch axis of E episodes, with
    the batch split evenly across `jax.local_devices()`.

    Args:
      per_episode: a pure function of one episode's arguments.
      in_axes: per argument, 0 (batched: every leaf has a leading (E,) axis) or None (shared
        by every episode, e.g. policy parameters).
    Returns:
      `batched(*args)`, whose outputs have the leading (E,) axis. With one device it is
      jit(vmap(per_episode)). With D devices E is padded to a multiple of D by repeating the
      last episode (whose extra results are dropped), so any E runs, and one compiled program
      serves every E of the same padded size. Only local devices are used, so a multi-process
      run's process 0 evaluates alone.
    """
    in_axes = tuple(in_axes)
    for axis in in_axes:
        if axis not in (0, None):
            raise ValueError(f"in_axes must be 0 or None per argument, got {in_axes!r}")
    vmapped = jax.vmap(per_episode, in_axes=in_axes)
    devices = jax.local_devices()
    if len(devices) == 1:
        return jax.jit(vmapped)
    count = len(devices)
    # A named axis: an unnamed one is printed into the program with its memory address, so
    # each process lowered a different program and the persistent cache never hit.
    mapped = jax.pmap(vmapped, axis_name="episodes", in_axes=in_axes, devices=devices)

    def batched(*args):
        sizes = {np.shape(leaf)[0] for arg, axis in zip(args, in_axes) if axis == 0
                 for leaf in jax.tree_util.tree_leaves(arg)}
        if len(sizes) != 1:
            raise ValueError(f"the batched arguments disagree on the batch size: {sorted(sizes)}")
        size = sizes.pop()
        padded = -(-size // count) * count

        def split(x):  # (E, ...) -> (D, padded / D, ...), the last episode repeated
            x = pad_batch(x, padded)
            return x.reshape((count, padded // count) + x.shape[1:])

        split_args = [jax.tree_util.tree_map(split, arg) if axis == 0 else arg
                      for arg, axis in zip(args, in_axes)]
        out = mapped(*split_args)
        return jax.tree_util.tree_map(
            lambda y: y.reshape((padded,) + y.shape[2:])[:size], out)

    return batched
