"""Workpiece surfaces as data, sampled alike in numpy and jax.numpy (no MuJoCo, no JAX import).

Every part is one representation: a height grid (world z, m) on a regular world-xy lattice,
held in a bank that the cell shares by all its environments, plus a sum of smooth relief terms
(Gaussian bumps and plane waves) that each episode holds for itself. The built-in planar and
curved parts and a user's height map are grids without relief; a procedurally generated part
is a flat grid with relief drawn at every reset. So one compiled program serves every part.

Both engines meet the surface through the same analytic contact: the head (a sphere) touches a
contact plate whose pose follows the surface under the head every physics step
(`contact_point`, `plate_quaternion`): the tangent plane at the point whose normal passes
through the head's centre. The grid is interpolated by bicubic Catmull-Rom splines, so the
height and its slope are continuous (C1) and the plate never jumps.

Every function takes the array module `xp` (`numpy` or `jax.numpy`), as `grind_mjx.control`.
"""

from __future__ import annotations

from typing import NamedTuple

from grind_mjx.task import arrays

NUM_BUMPS = 3
NUM_WAVES = 2
NUM_RELIEF_TERMS = NUM_BUMPS + NUM_WAVES
"""Rows of a relief array (NUM_RELIEF_TERMS, 4): bumps (amplitude m, centre x m, centre y m,
width sigma m), then waves (amplitude m, kx rad/m, ky rad/m, phase rad): h = A cos(k.x + phase)."""
RELIEF_UNIFORMS = 4 * NUM_RELIEF_TERMS
"""Uniform draws consumed by `relief_from_uniforms`."""
CONTACT_ITERATIONS = 5
"""Fixed-point iterations of `contact_point`; each shrinks the error by about r / R (head over
surface radius). On the curved part's ends (slope 0.5) the touch height is off by 3.3 um after
3, 0.03 um after 5."""

PART_CENTRE_XY_M = (0.5, 0.0)
"""World (x, y) of every part's centre, under the arm's reach (m)."""
BUMP_SIGMA_RANGE_M = (0.025, 0.06)
WAVELENGTH_RANGE_M = (0.1, 0.3)
WAVE_MAX_ANGLE_RAD = 0.785
"""Procedural waves run within +-45 degrees of the x axis, so a path along x crosses them."""
PATH_WAVE_CURVATURE_SHARE = 0.6
"""Share of a procedural part's curvature budget (1 / min radius) its least path wave takes;
at most PATH_WAVE_MAX_FACTOR x that."""
SWING_MARGIN = 1.5
"""A procedural path wave is at least this much larger than the swing it guarantees: the
other terms may bend a chord by the rest."""
PATH_WAVE_MAX_FACTOR = 1.3
"""A path wave's amplitude is U(1, this) x its least one, with a random sign."""


class SurfaceBank(NamedTuple):
    """The height grids of a cell's parts, padded to one shape (P parts).

    grids_m: (P, NR, NC) world z of the undeformed surface (m); row index along world y,
      column index along world x. Entries past a part's own size repeat its edge.
    origin_xy_m: (P, 2) world (x, y) of grid[p, 0, 0] (m).
    step_xy_m: (P, 2) lattice spacing along x and y (m).
    size_xy: (P, 2) the part's own columns and rows (floats, for the clamping arithmetic).
    """

    grids_m: object
    origin_xy_m: object
    step_xy_m: object
    size_xy: object


def zero_relief(xp):
    """The relief of a part without procedural terms: (NUM_RELIEF_TERMS, 4) zeros."""
    return xp.zeros((NUM_RELIEF_TERMS, 4))


# ---------------------------------------------------------------------------------------------
# SAMPLING


def _catmull_rom(u_cells, n_cells, xp):
    """Indices, weights and their derivatives, each S + (4,), along one grid axis for queries
    of any shape S in grid units (`n_cells` of a shape that broadcasts to S). Outside [0, n - 1] the surface continues flat at its edge,
    so there the slope is zero."""
    u = xp.clip(u_cells, 0.0, n_cells - 1.0)
    i0 = xp.floor(u)
    t = (u - i0)[..., None]
    offsets = xp.asarray([-1.0, 0.0, 1.0, 2.0])
    last = xp.asarray(n_cells - 1.0)[..., None]
    idx = xp.clip(i0[..., None] + offsets, 0.0, last).astype(xp.int32)
    t2, t3 = t * t, t * t * t
    w = 0.5 * xp.concatenate([-t3 + 2 * t2 - t, 3 * t3 - 5 * t2 + 2, -3 * t3 + 4 * t2 + t,
                              t3 - t2], axis=-1)
    dw = 0.5 * xp.concatenate([-3 * t2 + 4 * t - 1, 9 * t2 - 10 * t, -9 * t2 + 8 * t + 1,
                               3 * t2 - 2 * t], axis=-1)
    inside = ((u_cells >= 0.0) & (u_cells <= n_cells - 1.0)).astype(w.dtype)[..., None]
    return idx, w, dw * inside


def grid_height(bank: SurfaceBank, part, x_m, y_m, xp):
    """(height m, dh/dx, dh/dy) of part `part`'s grid at world (x, y), bicubic; x and y of
    any one shape S, `part` an index of a shape that broadcasts to S; each result of shape S."""
    p = xp.asarray(part).astype(xp.int32)
    ox, oy = bank.origin_xy_m[p, 0], bank.origin_xy_m[p, 1]
    sx, sy = bank.step_xy_m[p, 0], bank.step_xy_m[p, 1]
    ix, wx, dwx = _catmull_rom((x_m - ox) / sx, bank.size_xy[p, 0], xp)
    iy, wy, dwy = _catmull_rom((y_m - oy) / sy, bank.size_xy[p, 1], xp)
    # S + (4 along y, 4 along x)
    g = bank.grids_m[p[..., None, None], iy[..., :, None], ix[..., None, :]]

    def blend(wy_, wx_):
        return xp.sum(wy_[..., :, None] * g * wx_[..., None, :], axis=(-2, -1))

    return blend(wy, wx), blend(wy, dwx) / sx, blend(dwy, wx) / sy


def relief_height(relief, x_m, y_m, xp):
    """(height m, dh/dx, dh/dy) of the relief terms R + (NUM_RELIEF_TERMS, 4) at world (x, y),
    of any one shape S that R broadcasts to."""
    bumps, waves = relief[..., :NUM_BUMPS, :], relief[..., NUM_BUMPS:, :]
    x, y = x_m[..., None], y_m[..., None]
    sigma2 = xp.maximum(bumps[..., 3], 1e-3) ** 2  # a zero row (no relief) must stay finite
    dx, dy = x - bumps[..., 1], y - bumps[..., 2]
    bump = bumps[..., 0] * xp.exp(-(dx * dx + dy * dy) / (2 * sigma2))
    phase = waves[..., 1] * x + waves[..., 2] * y + waves[..., 3]
    wave, slope = waves[..., 0] * xp.cos(phase), -waves[..., 0] * xp.sin(phase)
    return (xp.sum(bump, axis=-1) + xp.sum(wave, axis=-1),
            xp.sum(-bump * dx / sigma2, axis=-1) + xp.sum(slope * waves[..., 1], axis=-1),
            xp.sum(-bump * dy / sigma2, axis=-1) + xp.sum(slope * waves[..., 2], axis=-1))


def height(bank: SurfaceBank, part, relief, x_m, y_m, xp):
    """(height m, dh/dx, dh/dy) of the undeformed surface of an episode's part at world (x, y),
    of any one shape S (`part` and `relief`'s leading shape broadcast to S)."""
    x_m, y_m = xp.asarray(x_m), xp.asarray(y_m)
    g, gx, gy = grid_height(bank, part, x_m, y_m, xp)
    r, rx, ry = relief_height(relief, x_m, y_m, xp)
    return g + r, gx + rx, gy + ry


def normal_from_slopes(hx, hy, xp):
    """Unit surface normals S + (3,) (pointing out of the part) from the height's slopes
    dh/dx, dh/dy of shape S."""
    n = xp.stack([-hx, -hy, xp.ones_like(hx)], axis=-1)
    return n / xp.sqrt(xp.sum(n * n, axis=-1, keepdims=True))


def contact_point(bank: SurfaceBank, part, relief, centre_xy_m, lift_m, xp):
    """Point on the undeformed surface whose normal passes through a head centre, and that
    normal (world, unit, pointing out of the part): each S + (3,).

    Args:
      centre_xy_m: S + (2,) world (x, y) of the head sphere's centre (m).
      lift_m: the centre's distance from the undeformed surface along the normal (m): the head
        radius, plus the mount's (signed) deflection when the part is pressed; of a shape that
        broadcasts to S.
    The point solves p_xy = c_xy - lift n_xy(p_xy) by fixed-point iteration.
    """
    p_xy = centre_xy_m
    lift = xp.asarray(lift_m)[..., None]
    for _ in range(CONTACT_ITERATIONS):
        _, hx, hy = height(bank, part, relief, p_xy[..., 0], p_xy[..., 1], xp)
        p_xy = centre_xy_m - lift * normal_from_slopes(hx, hy, xp)[..., :2]
    h, hx, hy = height(bank, part, relief, p_xy[..., 0], p_xy[..., 1], xp)
    return xp.concatenate([p_xy, h[..., None]], axis=-1), normal_from_slopes(hx, hy, xp)


def touch_tcp_z(bank: SurfaceBank, part, relief, x_m, y_m, head_radius_m, xp):
    """World z of the TCP (the head's lowest point) when the head, centred above (x, y), just
    touches the undeformed surface (m); x and y of any one shape."""
    centre = xp.stack([xp.asarray(x_m), xp.asarray(y_m)], axis=-1)
    point, normal = contact_point(bank, part, relief, centre, head_radius_m, xp)
    return tcp_z_at_contact(point, normal, head_radius_m)


def tcp_z_at_contact(point, normal, head_radius_m):
    """World z of the TCP of a head touching the surface at `point` with `normal` (S + (3,)):
    the head's centre is a radius out along the normal, the TCP a radius below the centre."""
    return point[..., 2] + head_radius_m * normal[..., 2] - head_radius_m


def plate_quaternion(normal, xp):
    """(w, x, y, z) rotations S + (4,) taking the world z axis to `normal` S + (3,), the
    shortest ones."""
    n = normal
    q = arrays.stack_last([1.0 + n[..., 2], -n[..., 1], n[..., 0], xp.zeros_like(n[..., 0])],
                          xp)
    return q / xp.sqrt((q * q).sum(axis=-1, keepdims=True))


# ---------------------------------------------------------------------------------------------
# PROCEDURAL PARTS


def path_wave_number(swing_m, min_radius_m):
    """Wave number (rad/m) of a procedural part's path wave: the shortest wave of amplitude
    `swing_m` whose curvature uses at most `PATH_WAVE_CURVATURE_SHARE` of 1 / min_radius_m."""
    return (PATH_WAVE_CURVATURE_SHARE / (min_radius_m * swing_m)) ** 0.5


def procedural_path(centre_xy_m, swing_m, min_radius_m, travel_m, np_):
    """Waypoints (n, 2) (world x, y, m) of every procedural part of a config: the zero
    crossings of its path wave, half a wavelength L apart, along x, centred on the part; as
    few chords as cover `travel_m` (n - 1 = ceil(travel / L))."""
    half_wave = 3.141592653589793 / path_wave_number(swing_m, min_radius_m)
    chords = max(1, int(np_.ceil(travel_m / half_wave - 1e-9)))
    offsets = half_wave * (np_.arange(chords + 1) - chords / 2)
    return np_.stack([centre_xy_m[0] + offsets, centre_xy_m[1] + 0 * offsets], axis=1)


def relief_from_uniforms(u, centre_xy_m, half_extent_xy_m, max_relief_m, min_radius_m,
                         swing_m, path_start_x_m, xp):
    """A random smooth part's relief (NUM_RELIEF_TERMS, 4) from `RELIEF_UNIFORMS` draws of
    U[0, 1); its taught path is `procedural_path`.

    The part is a sum of a *path wave* and random terms:
      * the path wave runs along x with amplitude `swing_m` and the wave number of
        `path_wave_number`, with a zero at `path_start_x_m`; the waypoints sit on its zero
        crossings, half a wavelength L apart, so at each chord's middle the chord misses the wave by `swing_m`;
      * 3 bumps: amplitude ~ U(-1, 1), centre ~ U over the part's extent, sigma
        ~ U(BUMP_SIGMA_RANGE_M); 1 wave: amplitude ~ U(-1, 1), wavelength
        ~ U(WAVELENGTH_RANGE_M), direction ~ U(+-WAVE_MAX_ANGLE_RAD) from x, phase ~ U(0, 2 pi).
        Their amplitudes are scaled by one common factor, the largest for which three bounds
        hold: the whole relief (sum of |bump| + 2 |wave| amplitudes, path wave included)
        <= max_relief_m; the whole curvature (sum of |A| / sigma^2 and |A| k^2, which bounds
        the Hessian's norm) <= 1 / min_radius_m; and their own curvature <= 8 (swing_m -
        swing_m / SWING_MARGIN) / L^2, which bounds how far they can bend a chord of length L.
    So every part stays within both limits, and each chord misses the surface by at least
    swing_m / SWING_MARGIN somewhere (two uniforms of the 20 are unused).
    """
    u = xp.reshape(u, (NUM_RELIEF_TERMS, 4))
    b, w = u[:NUM_BUMPS], u[NUM_BUMPS + 1:]
    k_path = path_wave_number(swing_m, min_radius_m)
    half_wave = 3.141592653589793 / k_path  # L (m)
    path_a = (1 + (PATH_WAVE_MAX_FACTOR - 1) * u[NUM_BUMPS, 1]) * swing_m
    sign = xp.where(u[NUM_BUMPS, 0] < 0.5, -1.0, 1.0)
    x0 = path_start_x_m
    sig_lo, sig_hi = BUMP_SIGMA_RANGE_M
    sigma = sig_lo + b[:, 3] * (sig_hi - sig_lo)
    bump_a = 2 * b[:, 0] - 1
    cx = centre_xy_m[0] + (2 * b[:, 1] - 1) * half_extent_xy_m[0]
    cy = centre_xy_m[1] + (2 * b[:, 2] - 1) * half_extent_xy_m[1]
    lam_lo, lam_hi = WAVELENGTH_RANGE_M
    k = 2 * 3.141592653589793 / (lam_lo + w[:, 1] * (lam_hi - lam_lo))
    angle = (2 * w[:, 2] - 1) * WAVE_MAX_ANGLE_RAD
    wave_a = 2 * w[:, 0] - 1
    # floored: all amplitudes drawn exactly zero must not divide by zero
    relief_bound = xp.maximum(xp.sum(xp.abs(bump_a)) + 2 * xp.sum(xp.abs(wave_a)), 1e-9)
    curvature_bound = xp.maximum(
        xp.sum(xp.abs(bump_a) / sigma**2) + xp.sum(xp.abs(wave_a) * k**2), 1e-9)
    curvature_left = xp.minimum(1.0 / min_radius_m - path_a * k_path**2,
                                8 * (path_a - swing_m / SWING_MARGIN) / half_wave**2)
    scale = xp.minimum((max_relief_m - 2 * path_a) / relief_bound,
                       curvature_left / curvature_bound)
    bumps = xp.stack([scale * bump_a, cx, cy, sigma], axis=1)
    # sin(k (x - x0)) = cos(k x - k x0 - pi / 2): zero at every waypoint x0 + j L
    path_wave = xp.stack([sign * path_a, xp.asarray(k_path), xp.asarray(0.0),
                          xp.asarray(-k_path * x0 - 3.141592653589793 / 2)])[None]
    waves = xp.stack([scale * wave_a, k * xp.cos(angle), k * xp.sin(angle),
                      2 * 3.141592653589793 * w[:, 3]], axis=1)
    return xp.concatenate([bumps, path_wave, waves])
