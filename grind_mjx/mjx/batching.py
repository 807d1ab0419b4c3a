"""One batch of episodes spread over this process's devices.

On a CPU, `grind_mjx.runtime.split_cpu_into_devices` exposes the cores as XLA devices, and one MJX
batch runs on one of them only. Training already runs on all of them (brax's pmap); the
evaluation rollouts use this, so that a validation or a summary runs on every core too.
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

PMAP_AXIS_NAME = "i"
"""The device axis of the evaluation rollouts: the name brax's PPO gives its own."""


def pad_batch(x, size: int) -> np.ndarray:
    """(E, ...) -> (size, ...) numpy, the last row repeated (size >= E >= 1): a batch filled up
    to a compiled program's shape, whose extra results the caller drops."""
    x = np.asarray(x)
    return np.concatenate([x, np.repeat(x[-1:], size - len(x), axis=0)]) if size > len(x) else x


def as_device_values(tree):
    """`tree`, each leaf as a value of the pmapped function of `over_local_devices_batched`.

    Inside a pmap JAX types a value with the devices' mesh, but a constant that reaches the
    output of a vmapped function unchanged (fields of an environment's template state) keeps
    an empty one. A jitted function's trace is reused only for the same types, and in brax's
    training program, where states come in through its pmap, every leaf has the mesh. A
    select between a leaf and itself on a condition that lives on the devices gives the leaf
    the mesh; XLA removes it.
    """
    on_device = jax.lax.axis_index(PMAP_AXIS_NAME) >= 0
    return jax.tree_util.tree_map(
        lambda x: jax.lax.select(jnp.broadcast_to(on_device, jnp.shape(x)), x, x), tree)


def over_local_devices_batched(per_batch: Callable, in_axes: Sequence[int | None]) -> Callable:
    """`batched(*args)`: `per_batch`, a function of a batch of episodes, run on E episodes
    split evenly across `jax.local_devices()`.

    Args:
      per_batch: a pure function of (B, ...) batched arguments (and shared ones) with (B, ...)
        outputs, for any B.
      in_axes: per argument, 0 (batched: every leaf has a leading (E,) axis) or None (shared
        by every episode, e.g. policy parameters).
    Returns:
      `batched(*args)`, whose outputs have the leading (E,) axis: per_batch pmapped over
      the D devices (axis `PMAP_AXIS_NAME`, also for D = 1, as brax's training does). E is
      padded to a multiple of D by repeating the last episode (whose extra results are
      dropped), so any E runs, and one compiled program serves every E of the same padded
      size. Only local devices are used, so a multi-process run's process 0 evaluates alone.
    """
    in_axes = tuple(in_axes)
    for axis in in_axes:
        if axis not in (0, None):
            raise ValueError(f"in_axes must be 0 or None per argument, got {in_axes!r}")
    devices = jax.local_devices()
    count = len(devices)
    # A named axis: an unnamed one is printed into the program with its memory address, so
    # each process lowered a different program and the persistent cache never hit. The name
    # is brax's: the axis is part of JAX's tracing context, and with the training program's
    # name the environment's jitted period and reset (`grind_mjx.mjx.env.GrindEnv`) are traced once for both.
    mapped = jax.pmap(per_batch, axis_name=PMAP_AXIS_NAME, in_axes=in_axes, devices=devices)

    def split_args(args):
        """(E, ...) batched arguments -> (D, padded / D, ...), the last episode repeated."""
        sizes = {np.shape(leaf)[0] for arg, axis in zip(args, in_axes) if axis == 0
                 for leaf in jax.tree_util.tree_leaves(arg)}
        if len(sizes) != 1:
            raise ValueError(f"the batched arguments disagree on the batch size: {sorted(sizes)}")
        size = sizes.pop()
        padded = -(-size // count) * count

        def split(x):
            x = pad_batch(x, padded)
            return x.reshape((count, padded // count) + x.shape[1:])

        return size, padded, [jax.tree_util.tree_map(split, arg) if axis == 0 else arg
                              for arg, axis in zip(args, in_axes)]

    def batched(*args):
        size, padded, split = split_args(args)
        out = mapped(*split)
        return jax.tree_util.tree_map(
            lambda y: y.reshape((padded,) + y.shape[2:])[:size], out)

    # `batched.lower(*args)`: the pmapped program traced and lowered for these arguments,
    # not compiled (for inspecting what a call would trace).
    batched.lower = lambda *args: mapped.lower(*split_args(args)[2])
    return batched
