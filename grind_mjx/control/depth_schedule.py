"""The force that leaves the target depth along a pass: F*(t), from the feed and the part.

Preston's law over the Hertz patch gives the centre-line depth of a pass (docs/removal.md):
h = 3 k_p v_c F / (4 a v), with the patch radius a = (3 F R* / (4 E*))^(1/3), R* the head's
radius R and the part's curvature along the path kappa combined (R* = R / (1 + kappa R)), and
v the speed at which the contact point moves. On a part curved along the path the contact moves
at the head centre's feed over (1 + kappa L), L the head centre's distance from the undeformed
surface: the head's radius less the mount's deflection under the force, L = R - F / k (k the
part's stiffness). So

    h ~ v_c(v) F^(2/3) (1 + kappa R)^(1/3) (1 + kappa L) / v,

and the force that holds h at h* is

    F*(v, kappa) = F_flat (v v_c(v_feed) / (v_feed v_c(v)))^(3/2) (1 + kappa R)^(-1/2)
                   (1 + kappa L)^(-3/2),

F_flat the force that leaves h* on flat stock at the feed speed. L is taken at the force the
same formula gives with L = R (within a few % of F*), and kappa where a head centre that far
from the undeformed part touches it: on a slope that point lies L sin(slope) from under the
centre, and on random parts the curvature there sets the depth. F* is floored at
`FLOOR_FRACTION` x F_flat so that the head stays on the part while the feed is at rest.

A cell knows all of it before the pass: the feed profile from its path planner, the part's
curvature from its model (a CAD model or a scan) and its stiffness, as the path taught for it
does (`reteach_per_stiffness`). `RemovalConfig.schedule_force` makes the
episode's force target F* (the "force_error" reward term's) and adds F* / F_target of the
coming periods to the observation (`force_preview`). Numpy or jax.numpy, as the rest of the
control code.
"""

from __future__ import annotations

from grind_mjx.control import removal
from grind_mjx.control.geometry import feed_speed_m_per_s, path_arc_m, path_point
from grind_mjx.task import surfaces
from grind_mjx.task.config import CellConfig

FLOOR_FRACTION = 0.1
"""F* is at least this x F_flat: the head stays pressed lightly while the feed is at rest."""
CURVATURE_BASE_M = 0.004
"""The part's curvature along the path is the turn of its normal over this arc (m): about the
patch's diameter at 10 N, so the curvature is the patch's mean; over a shorter arc float32's
slopes (MJX) would round the turn to 0.1 %."""
MAX_CURVATURE_RADII = 0.5
"""|kappa R| and |kappa L| are clipped to this: the parts allowed curve no tighter than twice the
head's radius."""


def flat_force_n(target_force_n, cfg: CellConfig, head_radius_m, xp):
    """F_flat (N): the force whose pass leaves h* on flat stock at the feed speed (h* =
    `removal.target_depth_um`, or with 0 there the target force's own depth: F_flat = F_target)."""
    if not cfg.removal.target_depth_um:
        return target_force_n
    flat = removal.flat_stock_depth_m(target_force_n, cfg, head_radius_m, xp)
    return target_force_n * (cfg.removal.target_depth_um * 1e-6 / flat) ** 1.5


def feed_factor(speed_m_per_s, cfg: CellConfig, head_radius_m, xp):
    """F* / F_flat on flat stock at feed `speed_m_per_s` (m/s, any shape): the Hertz depth's
    (v v_c(v_feed) / (v_feed v_c(v)))^(3/2), 0 at rest, 1 at the feed speed."""
    v_c = removal.cutting_speed_m_per_s(speed_m_per_s, cfg, head_radius_m, xp)
    v_c_feed = removal.cutting_speed_m_per_s(cfg.feed_speed_m_per_s, cfg, head_radius_m, xp)
    return xp.maximum(speed_m_per_s * v_c_feed / (cfg.feed_speed_m_per_s * v_c), 0.0) ** 1.5


def path_curvature_per_m(consts, params, path, arc_m, xp, lift_m=None):
    """kappa (1/m, + convex) of the episode's undeformed part along its taught path at arc
    lengths `arc_m` (B + (N,), m): the turn of the surface normal over `CURVATURE_BASE_M` of
    path, under the head's centre, or with `lift_m` (B + (N,), m) where a head centre that far
    from the undeformed surface touches it (`surfaces.contact_point`)."""
    waypoints, cum_arc = path.waypoints_m[..., None, :, :], path.cum_arc_m[..., None, :]
    part, relief = params.part[..., None], params.relief[..., None, :, :]

    def surface_point(arc):  # (point, normal) B + (N, 3)
        xy = path_point(waypoints, cum_arc, arc, xp)[..., :2]
        if lift_m is not None:
            return surfaces.contact_point(consts.bank, part, relief, xy, lift_m, xp)
        h, hx, hy = surfaces.height(consts.bank, part, relief, xy[..., 0], xy[..., 1], xp)
        return (xp.concatenate([xy, h[..., None]], axis=-1),
                surfaces.normal_from_slopes(hx, hy, xp))

    (p0, n0), (p1, n1) = (surface_point(arc_m - 0.5 * CURVATURE_BASE_M),
                          surface_point(arc_m + 0.5 * CURVATURE_BASE_M))
    move = p1 - p0
    return ((n1 - n0) * move).sum(axis=-1) / xp.maximum((move * move).sum(axis=-1), 1e-12)


def force_schedule_n(consts, params, path, cfg: CellConfig, xp):
    """B + (T + 2,): F* (N) of each control period, entry j the period that ends j periods
    into the episode (T = `cfg.episode_steps`; entry 0 is the one before the first)."""
    head = consts.head_radius_m
    periods = xp.arange(cfg.episode_steps + 2) * 1.0
    feed = feed_factor(feed_speed_m_per_s(periods, cfg, xp), cfg, head, xp)
    middle = path_arc_m(path.start_arc_m[..., None], periods - 0.5, cfg, xp)
    flat = flat_force_n(params.target_force_n, cfg, head, xp)[..., None]

    def clipped(kappa_times_m):
        return xp.clip(kappa_times_m, -MAX_CURVATURE_RADII, MAX_CURVATURE_RADII)

    # first the force with L = R and the curvature under the head's centre; the mount's
    # deflection under it sets L and where the head touches, whose curvature sets F*
    kappa_r = clipped(path_curvature_per_m(consts, params, path, middle, xp) * head)
    pressed = flat * xp.maximum(feed * (1.0 + kappa_r) ** -2.0, FLOOR_FRACTION)
    lift = head - pressed / xp.asarray(params.stiffness_n_per_m)[..., None]
    kappa = path_curvature_per_m(consts, params, path, middle, xp, lift)
    kappa_r, kappa_l = clipped(kappa * head), clipped(kappa * lift)
    return flat * xp.maximum(feed * (1.0 + kappa_r) ** -0.5 * (1.0 + kappa_l) ** -1.5,
                             FLOOR_FRACTION)


def _at(schedule_n, index, xp):
    """B + (K,): `schedule_n` (B + (T + 2,)) at the integer entries `index` (B + (K,))."""
    if xp.ndim(schedule_n) == 1:
        return schedule_n[index]
    return xp.take_along_axis(schedule_n, xp.asarray(index).astype(xp.int32), axis=-1)


def scheduled_force_n(schedule_n, periods, xp):
    """B: `schedule_n` (B + (T + 2,), `force_schedule_n`) at integer `periods` (B)."""
    return _at(schedule_n, xp.asarray(periods)[..., None], xp)[..., 0]


def force_preview(schedule_n, step, target_force_n, cfg: CellConfig, xp):
    """B + (P + 1,): F* over the target force for the coming period and each of the P =
    `cfg.path_preview_steps` after it (the last entry held past the episode's end); `step`
    (B) the periods done."""
    ahead = xp.arange(cfg.path_preview_steps + 1)
    index = xp.minimum(xp.asarray(step)[..., None] + 1 + ahead, cfg.episode_steps + 1)
    return _at(schedule_n, index, xp) / xp.asarray(target_force_n)[..., None]
