"""The removal grid's cells: the window of them a control period's patch can touch, and
reading and adding depth there (numpy or jax.numpy, `xp`), for `grind_mjx.control.removal`.

jax compiles one window shape, the largest patch's (`removal.window_shape`); numpy sizes it
by the patch it holds (`numpy_window`) and indexes one episode's grid by views and a batch's
by flat indices, which give the same cells at a fraction of the cost.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from grind_mjx.task import arrays


def numpy_window(window, reach_m, cell_m: float):
    """For numpy, the square of cells within `reach_m` (B, m; the largest of the batch
    counts) of the window's centre, in place of the compiled program's fixed `window`
    (`window_shape`), which it never exceeds: numpy's arrays may change shape from period to
    period, and a patch at the target force covers a fifth of the cells the one at the safety
    force needs. The cells left out have zero weight, so the results are the same to
    rounding."""
    reach = reach_m if isinstance(reach_m, float) else float(np.max(reach_m))
    if not math.isfinite(reach):
        return window
    side = 2 * (math.ceil(reach / cell_m) + 1) + 1
    return min(side, window[0]), min(side, window[1])


class Block(NamedTuple):
    """A window as a block of one episode's grid (jax): its first row and column (int32
    scalars, traced), its shape (w_y, w_x), and the `xp` that holds lax's `dynamic_slice`
    and `dynamic_update_slice` (`grind_mjx.mjx.env.JAX_WITH_SLICES`)."""

    row: object
    col: object
    shape: tuple
    xp: object


def cells_around(depth_m, origin_xy_m, centre_xy_m, window, cell_m: float, xp):
    """(index, x B + (1, w_x), y B + (w_y, 1)): the square of cells around `centre_xy_m`
    (B + (2,), m) that a period's patch can touch, as an index into `depth_m` B + (Gy, Gx)
    and its cells' centres (m). Its shape is `window`: jax's is fixed (`window_shape`, one
    compiled program), numpy's may be `numpy_window`'s; its place is clipped into the grid.
    `cell_m`: the cells' side (m)."""
    gy, gx = depth_m.shape[-2:]
    wy, wx = window
    batch = depth_m.shape[:-2]
    if xp is np and not batch:
        # one numpy episode: the same cells, found with floats and taken as a view of the
        # grid rather than gathered (its removal and its reads cost a fraction as much)
        (cx, cy), (ox, oy) = centre_xy_m.tolist(), origin_xy_m.tolist()
        u0, u1 = (cx - ox) / cell_m, (cy - oy) / cell_m
        if math.isfinite(u0) and math.isfinite(u1):
            c0 = min(max(math.floor(u0) - wx // 2, 0), gx - wx)
            r0 = min(max(math.floor(u1) - wy // 2, 0), gy - wy)
            x = origin_xy_m[0] + half_offsets(gx)[None, c0:c0 + wx] * cell_m
            y = origin_xy_m[1] + half_offsets(gy)[r0:r0 + wy, None] * cell_m
            return (slice(r0, r0 + wy), slice(c0, c0 + wx)), x, y
    u = (centre_xy_m - origin_xy_m) / cell_m
    c0 = xp.minimum(xp.maximum(xp.floor(u[..., 0]).astype(xp.int32) - wx // 2, 0), gx - wx)
    r0 = xp.minimum(xp.maximum(xp.floor(u[..., 1]).astype(xp.int32) - wy // 2, 0), gy - wy)
    cols = c0[..., None] + xp.arange(wx)
    rows = r0[..., None] + xp.arange(wy)
    if hasattr(xp, "dynamic_slice") and not batch:
        # one jax episode (vmapped over a batch), with lax's slices at hand (the MJX step's
        # `xp`): the window as a block of the grid, which XLA reads and writes as one slice
        # per episode, where a gather of index arrays handles every cell's index apart
        index = Block(r0, c0, (wy, wx), xp)
    elif arrays.is_numpy(xp) and depth_m.flags.c_contiguous:
        # numpy: one flat index per cell, which it gathers and adds at 3-5x faster than a
        # tuple of broadcast indices (`gather`, `add_at`)
        episode = np.arange(math.prod(batch)).reshape(batch + (1, 1))
        index = (episode * gy + rows[..., :, None]) * gx + cols[..., None, :]
    else:
        lead = tuple(xp.arange(n).reshape((n,) + (1,) * (len(batch) - i + 1))
                     for i, n in enumerate(batch))
        index = lead + (rows[..., :, None], cols[..., None, :])
    x = origin_xy_m[..., 0, None, None] + (cols[..., None, :] + 0.5) * cell_m
    y = origin_xy_m[..., 1, None, None] + (rows[..., :, None] + 0.5) * cell_m
    return index, x, y


@arrays.numpy_constant
def half_offsets(n: int) -> np.ndarray:
    """(n,): 0.5, 1.5, ..., n - 0.5, the cells' centres in cells from the grid's edge."""
    return np.arange(n) + 0.5


def add_at(depth_m, index, values):
    """`depth_m` with `values` added at `index` (whose cells are distinct). jax: a new array.
    numpy: `depth_m` itself, added to in place: a copy of the whole grid every period (21k
    cells per episode, for a batch of episodes) would cost more than the removal itself, so
    an older `RemovalState` of the same episode shares the newer depths."""
    if isinstance(index, Block):
        start = (index.row, index.col)
        return index.xp.dynamic_update_slice(
            depth_m, index.xp.dynamic_slice(depth_m, start, index.shape) + values, start)
    if hasattr(depth_m, "at"):  # a jax array
        return depth_m.at[index].add(values)
    if isinstance(index, np.ndarray):  # flat indices into a C-ordered grid (`cells_around`)
        depth_m.reshape(-1)[index] += values
    else:
        depth_m[index] += values
    return depth_m


def gather(depth_m, index):
    """`depth_m`'s cells at `index` (`cells_around`): B + (w_y, w_x)."""
    if isinstance(index, Block):
        return index.xp.dynamic_slice(depth_m, (index.row, index.col), index.shape)
    return depth_m.reshape(-1)[index] if isinstance(index, np.ndarray) else depth_m[index]
