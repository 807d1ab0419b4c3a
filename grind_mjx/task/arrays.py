"""Array operations shared by numpy and jax.numpy (`xp`) whose numpy forms cost more than the
arithmetic on the twin's tiny arrays.

The control semantics run one episode at a time in the twin, on arrays of 3 to 36 numbers.
There numpy's general `stack`, `clip`, `all` and `eye` spend several microseconds each on
argument handling, and a control period calls them dozens of times: more than its physics. Each
helper here takes a direct numpy path that gives the same numbers, bit for bit (a test holds
the twin's traces to the general code's), and hands jax.numpy its own function unchanged, so
the compiled MJX program is the same.
"""

from __future__ import annotations

import functools

import numpy as np


def stack_last(parts, xp):
    """`xp.stack(parts, axis=-1)`: arrays of one shape S into S + (len(parts),)."""
    if xp is not np:
        return xp.stack(parts, axis=-1)
    out = np.empty(np.broadcast(*parts).shape + (len(parts),), np.result_type(*parts))
    for i, part in enumerate(parts):
        out[..., i] = part
    return out


def cross(a, b, xp):
    """Cross products S + (3,) of vectors S + (3,): the arithmetic of `xp.cross`, written out
    because numpy's general `cross` costs more than the products on a single pair."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return stack_last([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], xp)


def clip(x, low, high, xp):
    """`xp.clip(x, low, high)` (NaN stays NaN), for low <= high."""
    if xp is not np:
        return xp.clip(x, low, high)
    return np.minimum(np.maximum(x, low), high)


def all_last(x, xp):
    """`xp.all(x, axis=-1)`."""
    if xp is not np:
        return xp.all(x, axis=-1)
    x = np.asarray(x)
    return x.all() if x.ndim == 1 else x.all(axis=-1)


def numpy_constant(build):
    """Decorator: `build(*args)` (hashable args) -> a numpy array built once per args and
    shared read-only, so no caller can change it for the others."""
    @functools.lru_cache(maxsize=None)
    @functools.wraps(build)
    def built(*args):
        array = build(*args)
        array.flags.writeable = False
        return array
    return built


def eye(n: int, xp):
    """`xp.eye(n)`; numpy's is built once per size and is read-only."""
    return _numpy_eye(n) if xp is np else xp.eye(n)


_numpy_eye = numpy_constant(np.eye)


class GeneralNumpy:
    """numpy under another name, for checks and benchmarks of the fast paths: as `xp`,
    `xp is np` is False, so every function takes its general path (the one jax.numpy
    takes), computed by numpy (`Twin.xp`)."""

    def __getattr__(self, name):
        return getattr(np, name)


def is_numpy(xp) -> bool:
    """Whether `xp` is numpy, under its own name or as `GeneralNumpy`: no compiled program,
    so an array's shape may follow the data from call to call."""
    return xp is np or isinstance(xp, GeneralNumpy)
