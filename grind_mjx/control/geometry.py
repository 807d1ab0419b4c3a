"""Geometry of a control period: the taught path on the part, the contact plate's pose under
the head, and the damped-least-squares IK (numpy or jax.numpy, `xp`)."""

from __future__ import annotations

import numpy as np

from grind_mjx.control import removal as removal_model
from grind_mjx.control import tool_pose
from grind_mjx.control.state import ControlState, EpisodeParams, Path
from grind_mjx.task import arrays, surfaces
from grind_mjx.task.arrays import cross
from grind_mjx.task.config import CellConfig

NULLSPACE_GAIN = 0.1
"""Fraction of the posture error toward home corrected per control step in the IK's null space."""


def path_point(waypoints_m, cum_arc_m, arc_m, xp):
    """TCP position (3,) on the taught path at arc length `arc_m` (m), clamped at its ends:
    linear along the chord that holds it.

    Args:
      waypoints_m: (N, 3) waypoints (m); cum_arc_m: (N,) arc length at each waypoint (m),
        increasing; arc_m: a scalar (m).
    """
    if (xp is np and waypoints_m.ndim == 2 and waypoints_m.dtype == np.float64
            and np.ndim(arc_m) == 0):
        return _path_point_one(waypoints_m, cum_arc_m, float(arc_m))
    arc = xp.clip(arc_m, cum_arc_m[..., 0], cum_arc_m[..., -1])[..., None]
    # the chord's index: how many interior waypoints lie at or before the arc
    chord = xp.sum(arc >= cum_arc_m[..., 1:-1], axis=-1)
    # Every chord's point at this arc, then the one chord's picked by a one-hot sum (exact:
    # one term is x 1, the rest x 0); it broadcasts like arithmetic, in numpy and jax alike.
    a0, a1 = cum_arc_m[..., :-1], cum_arc_m[..., 1:]
    t = (arc - a0) / xp.maximum(a1 - a0, 1e-12)
    p0 = waypoints_m[..., :-1, :]
    points = p0 + t[..., None] * (waypoints_m[..., 1:, :] - p0)
    hot = (chord[..., None] == xp.arange(cum_arc_m.shape[-1] - 1)).astype(points.dtype)
    return xp.sum(hot[..., None] * points, axis=-2)


def _path_point_one(waypoints_m, cum_arc_m, arc_m: float):
    """`path_point` for one numpy episode and one arc, on its one chord: the same arithmetic,
    so the same bits (the one-hot sum adds exact zeros), without the per-chord arrays whose
    numpy calls cost far more than the arithmetic."""
    cum = cum_arc_m.tolist()
    arc = min(max(arc_m, cum[0]), cum[-1])
    chord = sum(arc >= a for a in cum[1:-1])
    a0, a1 = cum[chord], cum[chord + 1]
    t = (arc - a0) / max(a1 - a0, 1e-12)
    p0, p1 = waypoints_m[chord], waypoints_m[chord + 1]
    return p0 + t * (p1 - p0)


def path_arc_m(start_arc_m, periods, cfg: CellConfig, xp):
    """Arc length (m) the head's centre has reached `periods` control periods into the
    episode (a scalar or array; fractions allowed), from `start_arc_m`.

    Without a feed ramp the head moves at `feed_speed_m_per_s` throughout. With one
    (`feed_acceleration_m_per_s2` > 0) the speed rises from rest at that acceleration, holds,
    and falls to rest at the episode's end: a trapezoidal profile, as a path planner's.
    """
    if not cfg.feed_ramp_s:
        return start_arc_m + cfg.feed_speed_m_per_s * cfg.control_period_s * periods
    v, a, ramp, end = (cfg.feed_speed_m_per_s, cfg.feed_acceleration_m_per_s2, cfg.feed_ramp_s,
                       cfg.episode_s)
    t = arrays.clip(periods * cfg.control_period_s, 0.0, end, xp)
    cruise = v * (t - 0.5 * ramp)
    arc = xp.where(t < ramp, 0.5 * a * t * t,
                   xp.where(t > end - ramp, cfg.episode_travel_m - 0.5 * a * (end - t) ** 2,
                            cruise))
    return start_arc_m + arc


def feed_speed_m_per_s(periods, cfg: CellConfig, xp):
    """The head's mean speed along the path (m/s) over the control period that ends
    `periods` periods into the episode."""
    if not cfg.feed_ramp_s:
        return cfg.feed_speed_m_per_s + 0.0 * periods
    return (path_arc_m(0.0, periods, cfg, xp) - path_arc_m(0.0, periods - 1.0, cfg, xp)
            ) / cfg.control_period_s


def tcp_target(waypoints_m, cum_arc_m, arc_m, press_m, xp, tool_axis=None, head_radius_m=0.0):
    """Commanded TCP position (3,): the path point pushed `press_m` (m) along the tool.

    `tool_axis` None: the tool is vertical, and the push is along -world z. Otherwise the
    tool's z (3,) (`tool_pose.tool_rotation`): the head's centre stays where the path puts it,
    a head radius `head_radius_m` above the path point (the TCP of a vertical tool), and the
    TCP, a radius further along the tool, is pushed along it."""
    point = path_point(waypoints_m, cum_arc_m, arc_m, xp)
    if tool_axis is None:
        return point - xp.asarray([0.0, 0.0, 1.0]) * xp.asarray(press_m)[..., None]
    centre = point + xp.asarray([0.0, 0.0, head_radius_m])
    return centre + (head_radius_m + xp.asarray(press_m))[..., None] * tool_axis


def tool_rotation_at(consts, params: EpisodeParams, path: Path, arc_m, cfg: CellConfig, xp,
                     surface=None):
    """The commanded TCP orientation (3, 3) at arc length `arc_m` of the episode's `path`
    (`tool_pose.tool_rotation`; `surface` as there)."""
    if cfg.tool_axis == "vertical":
        return consts.rot_des
    point = path_point(path.waypoints_m, path.cum_arc_m, arc_m, xp)
    chord = None
    if cfg.tool_lead_deg or cfg.tool_tilt_deg:
        span = tool_pose.FEED_DIRECTION_SPAN_M
        chord = (path_point(path.waypoints_m, path.cum_arc_m, arc_m + span, xp)
                 - path_point(path.waypoints_m, path.cum_arc_m, arc_m - span, xp))
    return tool_pose.tool_rotation(consts, params, point, chord, cfg, xp, surface)


def part_contact(consts, params: EpisodeParams, centre_m, lift_m, xp, surface=None):
    """(point (3,), normal (3,)), world, of the episode's undeformed part under a head whose
    centre is at `centre_m` (3,), `lift_m` off the surface (`surfaces.contact_point`), with
    the part where the fixture put it: the centre is taken into the taught part's frame, the
    contact solved there and brought back. `surface`: the twin's `ScalarSurface`, or None."""
    fixture = params.fixture_rot is not None
    if fixture:
        centre_m = tool_pose.fixture_to_part(params, centre_m, xp)
    if surface is not None:
        point, normal = surface.contact_point(float(centre_m[0]), float(centre_m[1]),
                                              float(lift_m))
        point, normal = xp.asarray(point), xp.asarray(normal)
    else:
        point, normal = surfaces.contact_point(consts.bank, params.part, params.relief,
                                               centre_m[..., :2], lift_m, xp)
    if fixture:
        point, normal = tool_pose.fixture_to_world(params, point, normal, xp)
    return point, normal


def touch_tcp_z(consts, params: EpisodeParams, x_m, y_m, xp):
    """World z of the TCP with the head just touching the episode's undeformed part (m)."""
    return surfaces.touch_tcp_z(consts.bank, params.part, params.relief, x_m, y_m,
                                consts.head_radius_m, xp)


def episode_path(consts, params: EpisodeParams, xp) -> Path:
    """The taught path on the episode's part: its waypoints' (x, y) with z on the surface."""
    return path_and_start_contact(consts, params, xp)[0]


def path_and_start_contact(consts, params: EpisodeParams, xp):
    """(the episode's `Path`, and the undeformed surface's contact point (3,) and normal (3,)
    under the head at the path's start)."""
    xy = consts.waypoints_xy_m[params.part]
    z = surfaces.touch_tcp_z(consts.bank, params.part[..., None], params.relief[..., None, :, :],
                             xy[..., 0], xy[..., 1], consts.head_radius_m, xp)
    waypoints = xp.concatenate([xy, z[..., None]], axis=-1)
    segment = xp.sqrt(xp.sum((waypoints[..., 1:, :] - waypoints[..., :-1, :]) ** 2, axis=-1))
    cum_arc = xp.concatenate([xp.zeros_like(segment[..., :1]), xp.cumsum(segment, axis=-1)],
                             axis=-1)
    start_arc = consts.start_arc_m[params.part]
    start = path_point(waypoints, cum_arc, start_arc, xp)
    point, normal = surfaces.contact_point(consts.bank, params.part, params.relief,
                                           start[..., :2], consts.head_radius_m, xp)
    depth = surfaces.tcp_z_at_contact(point, normal, consts.head_radius_m) - start[..., 2]
    path = Path(waypoints, cum_arc, start_arc, depth)
    if params.fixture_rot is not None:  # the part sits off the pose the path was taught on
        centre = start + xp.asarray([0.0, 0.0, consts.head_radius_m])
        point, normal = part_contact(consts, params, centre, consts.head_radius_m, xp)
    return path, point, normal


def plate_frames(consts, state: ControlState, mount_q_m, cfg: CellConfig, xp, surface=None,
                 commanded=None):
    """Poses of the contact plate for the physics substeps of the current control period:
    positions (n, 3), quaternions (n, 4) and normals (n, 3), world, n = cfg.substeps.

    The plate is the tangent plane of the undeformed part at the point whose normal passes
    through the head's centre. That point is solved at the period's end (`plate_at`); its
    start is the previous period's end, held in `state`. The substeps interpolate between
    them, linearly in position and in normal. Over the 0.4 mm a period travels this stays
    within curvature x (0.2 mm)^2 / 2 of the exact tangent planes (0.4 um at the smallest
    radius allowed, 50 mm), at a tenth of the cost of solving every substep. The last row is
    the period's end, the next period's start. `surface`, `commanded`: see `plate_at`.
    """
    end_point, end_normal = plate_at(consts, state, 1.0, mount_q_m, cfg, xp, surface,
                                     commanded)
    if state.removal is not None:  # the part less what has been ground off, along its normal
        depth = removal_model.depth_under_head(
            state.removal, consts.removal_origin_xy_m[state.params.part],
            consts.removal_window_m.shape, end_point, cfg, xp)
        end_point = end_point - depth[..., None] * end_normal
    frac = substep_fractions(cfg.substeps, xp)
    start_point, start_normal = state.plate_point[..., None, :], state.plate_normal[..., None, :]
    point = start_point + frac * (end_point[..., None, :] - start_point)
    normal = start_normal + frac * (end_normal[..., None, :] - start_normal)
    normal = normal / xp.sqrt((normal * normal).sum(axis=-1, keepdims=True))
    return point, surfaces.plate_quaternion(normal, xp), normal


def substep_fractions(substeps: int, xp):
    """(n, 1): the fraction of a control period done at the end of each of its n physics
    substeps, 1/n to 1."""
    if xp is np:
        return _numpy_substep_fractions(substeps)
    return (xp.arange(substeps) + 1.0)[:, None] / substeps


@arrays.numpy_constant
def _numpy_substep_fractions(substeps: int) -> np.ndarray:
    return (np.arange(substeps) + 1.0)[:, None] / substeps


def plate_at(consts, state: ControlState, frac, mount_q_m, cfg: CellConfig, xp, surface=None,
             commanded=None):
    """(point (3,), normal (3,)) of the plate at fraction `frac` of the current control period
    (0: its start). The head centre is the commanded one: over the path point with the tool
    vertical; with the tool along the normal, moved along the tool's axis by the mount's
    deflection, which keeps it over the same point of a part square to the tool.
    `mount_q_m` is the mount's deflection along the normal (m, negative when pressed).

    `surface`: None, or for one unbatched numpy episode its `ScalarSurface`, which solves the
    same point with Python floats (the twin's fast path).
    `commanded`: None (the head follows the path), or for a robot that is commanded poses
    (`grind_mjx.deploy.TwinRobot`) the commanded head's centre at `frac` of the undeformed
    contact (3,) and its tool axis (3,), world, which replace the path's.
    """
    lift = consts.head_radius_m + mount_q_m
    if commanded is not None:
        centre, axis = commanded
        point = centre - xp.asarray([0.0, 0.0, consts.head_radius_m])
    else:
        path = state.path
        arc = path_arc_m(path.start_arc_m, state.step + frac, cfg, xp)
        point = path_point(path.waypoints_m, path.cum_arc_m, arc, xp)
    if cfg.tool_axis == "vertical" and state.params.fixture_rot is None:
        centre = point[..., :2]  # the vertical tool's own arithmetic, unchanged
        if surface is not None:
            point, normal = surface.contact_point(float(centre[0]), float(centre[1]),
                                                  float(lift))
            return xp.asarray(point), xp.asarray(normal)
        return surfaces.contact_point(consts.bank, state.params.part, state.params.relief,
                                      centre, lift, xp)
    if commanded is None:
        centre = point + xp.asarray([0.0, 0.0, consts.head_radius_m])
        if cfg.tool_axis == "normal":
            axis = tool_rotation_at(consts, state.params, path, arc, cfg, xp, surface)[..., :, 2]
    if cfg.tool_axis == "normal" or commanded is not None:
        centre = centre - xp.asarray(mount_q_m)[..., None] * axis
    return part_contact(consts, state.params, centre, lift, xp, surface)


def orientation_error(rot, rot_des, xp):
    """Rotation-vector-like error (3,) taking `rot` toward `rot_des` (both (3, 3), world)."""
    # the three columns' cross products at once, summed in column order
    c = cross(xp.swapaxes(rot, -1, -2), xp.swapaxes(rot_des, -1, -2), xp)
    return 0.5 * (c[..., 0, :] + c[..., 1, :] + c[..., 2, :])


def dls_ik(jac, pos_err_m, rot_err, q, q_home, damping, xp):
    """One damped-least-squares IK step with a null-space pull toward the home posture.

    Args:
      jac: (6, n) TCP Jacobian (position rows, then rotation rows) over the arm's n joints.
      pos_err_m: (3,) target minus current TCP position (m); rot_err: (3,) orientation error.
      q, q_home: (n,) current and home joint positions (rad).
    Returns:
      (n,) joint position targets (rad). With n = 6 the null space is empty.
    """
    err = xp.concatenate([pos_err_m, rot_err], axis=-1)
    jac_t = xp.swapaxes(jac, -1, -2)
    jjt = jac @ jac_t + (damping**2) * arrays.eye(6, xp)
    if xp is np:  # the same LAPACK solve against the identity (gesv), without building it
        jac_pinv = jac_t @ np.linalg.inv(jjt)
    else:
        jac_pinv = jac_t @ xp.linalg.solve(jjt, xp.broadcast_to(xp.eye(6), jjt.shape))
    null = arrays.eye(jac.shape[-1], xp) - jac_pinv @ jac
    return q + _apply(jac_pinv, err) + NULLSPACE_GAIN * _apply(null, q_home - q)


def _apply(matrix, vector):
    """matrix (m, n) times vector (n,)."""
    if vector.ndim == 1 and isinstance(vector, np.ndarray):  # numpy's own vector product
        return matrix @ vector
    return (matrix @ vector[..., None])[..., 0]
