"""One episode's surface sampled with Python floats: the twin's fast path for single queries.

`surfaces.contact_point` is written once for numpy and jax.numpy over batches. For a single
query in numpy it is dominated by the per-call cost of about a hundred small array operations
per height sample, which made one twin episode several times slower than its physics. `ScalarSurface` computes the same
Catmull-Rom spline and relief terms with `math` on floats, in the same order of operations;
it agrees with `surfaces.contact_point` to rounding (a test holds it within 1e-12 m and the
twin's force traces within 1e-9 N on every part family).
"""

from __future__ import annotations

import math

from grind_mjx.task.surfaces import CONTACT_ITERATIONS, NUM_BUMPS, SurfaceBank


class ScalarSurface:
    """The undeformed surface of one episode's part: its grid in the bank and its relief.

    Args:
      bank: the cell's `SurfaceBank` (numpy arrays).
      part: the episode's part index.
      relief: (NUM_RELIEF_TERMS, 4) the episode's relief (numpy); rows with zero amplitude
        contribute exactly zero in `surfaces.relief_height`, so they are skipped here.
    """

    def __init__(self, bank: SurfaceBank, part, relief):
        p = int(part)
        self._grid = bank.grids_m[p].tolist()  # rows along y, columns along x
        self._ox, self._oy = (float(v) for v in bank.origin_xy_m[p])
        self._sx, self._sy = (float(v) for v in bank.step_xy_m[p])
        self._nx, self._ny = (float(v) for v in bank.size_xy[p])
        rows = relief.tolist()
        self._bumps = [(a, cx, cy, max(s, 1e-3) ** 2) for a, cx, cy, s in rows[:NUM_BUMPS]
                       if a != 0.0]
        self._waves = [tuple(w) for w in rows[NUM_BUMPS:] if w[0] != 0.0]

    def height(self, x_m: float, y_m: float):
        """(height m, dh/dx, dh/dy) at world (x, y), as `surfaces.height`."""
        (ix0, ix1, ix2, ix3), (wx0, wx1, wx2, wx3), (dx0, dx1, dx2, dx3) = _catmull_rom(
            (x_m - self._ox) / self._sx, self._nx)
        iys, wys, dwys = _catmull_rom((y_m - self._oy) / self._sy, self._ny)
        h = hx = hy = 0.0
        grid = self._grid
        # unrolled over the four columns, in the batched code's order of additions
        for iy, wy, dwy in zip(iys, wys, dwys):
            row = grid[iy]
            g0, g1, g2, g3 = row[ix0], row[ix1], row[ix2], row[ix3]
            along_x = g0 * wx0 + g1 * wx1 + g2 * wx2 + g3 * wx3
            h += wy * along_x
            hx += wy * (g0 * dx0 + g1 * dx1 + g2 * dx2 + g3 * dx3)
            hy += dwy * along_x
        hx, hy = hx / self._sx, hy / self._sy
        bump_h = bump_x = bump_y = 0.0
        for a, cx, cy, sigma2 in self._bumps:
            dx, dy = x_m - cx, y_m - cy
            bump = a * math.exp(-(dx * dx + dy * dy) / (2 * sigma2))
            bump_h += bump
            bump_x += -bump * dx / sigma2
            bump_y += -bump * dy / sigma2
        wave_h = wave_x = wave_y = 0.0
        for a, kx, ky, phase in self._waves:
            angle = kx * x_m + ky * y_m + phase
            slope = -a * math.sin(angle)
            wave_h += a * math.cos(angle)
            wave_x += slope * kx
            wave_y += slope * ky
        return h + (bump_h + wave_h), hx + (bump_x + wave_x), hy + (bump_y + wave_y)

    def contact_point(self, centre_x_m: float, centre_y_m: float, lift_m: float):
        """((x, y, z) and unit normal (nx, ny, nz)) of the point whose normal passes through
        the head centre (centre_x_m, centre_y_m) at `lift_m` above it, as
        `surfaces.contact_point` (the same fixed-point iterations)."""
        px, py = centre_x_m, centre_y_m
        for _ in range(CONTACT_ITERATIONS):
            _, hx, hy = self.height(px, py)
            nx, ny, _ = _normal(hx, hy)
            px, py = centre_x_m - lift_m * nx, centre_y_m - lift_m * ny
        h, hx, hy = self.height(px, py)
        return (px, py, h), _normal(hx, hy)


def _normal(hx: float, hy: float):
    """The unit normal (3 floats) from the slopes, as `surfaces.normal_from_slopes`."""
    norm = math.sqrt(hx * hx + hy * hy + 1.0)
    return -hx / norm, -hy / norm, 1.0 / norm


def _catmull_rom(u_cells: float, n_cells: float):
    """(4 indices, 4 weights, 4 weight derivatives) along one axis, as
    `surfaces._catmull_rom` for one query: clamped to the grid, flat outside it."""
    top = n_cells - 1.0
    u = min(max(u_cells, 0.0), top)
    i0 = math.floor(u)
    t = u - i0
    last = int(top)
    t2, t3 = t * t, t * t * t
    if 0.0 <= u_cells <= top:
        dw = (0.5 * (-3 * t2 + 4 * t - 1), 0.5 * (9 * t2 - 10 * t), 0.5 * (-9 * t2 + 8 * t + 1),
              0.5 * (3 * t2 - 2 * t))
    else:
        dw = (0.0, 0.0, 0.0, 0.0)
    return ((i0 - 1 if i0 > 0 else 0, i0, i0 + 1 if i0 < last else last,
             i0 + 2 if i0 + 2 < last else last),
            (0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t),
             0.5 * (t3 - t2)), dw)
