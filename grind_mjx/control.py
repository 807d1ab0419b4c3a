"""The control semantics of the cell, written once for numpy and for jax.numpy.

Each function takes the array module `xp` (`numpy` or `jax.numpy`), so the MJX environment and
the plain-MuJoCo twin run the very same code: path, gravity compensation (eq. 1), observation
(eq. 11), reward (eq. 12), episode randomisation and the damped-least-squares IK.

Every function works on one episode or on a batch of them: arrays carry any leading batch shape
B before the shapes their docstrings give (the MJX environment vmaps one episode; the batched
twin, `grind_mjx.batch_twin`, passes B = (n,)).

Frames: the sensor (and TCP) frame's z axis points along the tool, into the workpiece. The tool
stays vertical; the normal force is the compensated force along the surface normal under the
head (`force_along_normal`), positive when the head presses: on a flat part, the sensor's z.
"""

from __future__ import annotations

from typing import Dict, NamedTuple

from grind_mjx import surfaces
from grind_mjx.config import MAX_SENSOR_DELAY_STEPS, CellConfig

GRAVITY_M_PER_S2 = 9.81
NULLSPACE_GAIN = 0.1
"""Fraction of the posture error toward home corrected per control step in the IK's null space."""
NUM_UNIFORMS = 11 + surfaces.RELIEF_UNIFORMS
"""Uniform draws consumed by `episode_from_uniforms`."""
WRENCH_SCALE = (1.0, 1.0, 1.0, 0.01, 0.01, 0.01)
"""Per-component scale of a sensor error set in N: the forces as given, the torques x 0.01 m
(as the config's sensor fields say). Bias, drift and noise all use it."""
NUM_SENSOR_UNIFORMS = 7
"""Uniform draws consumed by `sensor_from_uniforms`: drawn apart from the others (a second
generator or key), so that adding the sensor's delay and drift left every earlier episode as
it was."""


class EpisodeParams(NamedTuple):
    """What one episode's randomisation drew. Scalars, except `sensor_bias` (6,) (N, N m),
    `relief` (NUM_RELIEF_TERMS, 4) and `sensor_drift` (6,) (N/s, N m/s)."""

    offset_m: object
    """Initial normal offset from the taught contact start (m, + presses deeper)."""
    stiffness_n_per_m: object
    friction: object
    target_force_n: object
    sensor_bias: object
    part: object = 0
    """Index of the episode's part in its cell's `Cell.part_names`."""
    relief: object = None
    """The episode's relief terms (`grind_mjx.surfaces`); None (no relief) for a fixed part."""
    sensor_delay_steps: object = 0
    """Control periods between a sensor reading and the observation that carries it."""
    sensor_drift: object = None
    """Rate at which the sensor bias changes (N/s; N m/s for the torques); None: no drift."""


def as_params(params: EpisodeParams, xp, dtype) -> EpisodeParams:
    """`params` as arrays of `dtype` (the part index and the delay as int32), a missing relief
    and drift as zeros."""
    relief = surfaces.zero_relief(xp) if params.relief is None else params.relief
    drift = xp.zeros(6) if params.sensor_drift is None else params.sensor_drift
    floats = [xp.asarray(p, dtype=dtype) for p in params[:5]]
    return EpisodeParams(*floats, part=xp.asarray(params.part).astype(xp.int32),
                         relief=xp.asarray(relief, dtype=dtype),
                         sensor_delay_steps=xp.asarray(params.sensor_delay_steps).astype(
                             xp.int32),
                         sensor_drift=xp.asarray(drift, dtype=dtype))


class Path(NamedTuple):
    """An episode's taught path on its part (m): waypoints (W, 3) with their z on the surface,
    arc length (W,) at each, the start's arc length, and how far the start lies below the
    undeformed surface (a chord's sagitta on a curved part, 0 on a planar one)."""

    waypoints_m: object
    cum_arc_m: object
    start_arc_m: object
    start_depth_m: object


# ---------------------------------------------------------------------------------------------
# EPISODE RANDOMISATION


def episode_from_uniforms(u, cfg: CellConfig, consts, xp, part=None) -> EpisodeParams:
    """Maps `NUM_UNIFORMS` draws from U[0, 1) to one episode's parameters (on part index
    `part` if given, else on a part drawn from the cell's mix).

    Distributions (all independent):
      offset_m          ~ U(-initial_offset_range_m, +initial_offset_range_m)
      stiffness_n_per_m ~ log-uniform over stiffness_range_n_per_m
      friction          ~ U(friction_range)
      target_force_n    ~ U(target_force_range_n)
      sensor_bias       ~ U(-sensor_bias_range_n, +) per force component, that times 0.01 m for
                          the torque components
      part              ~ the cell's part mix (`consts.part_cdf`, cumulative weights)
      relief            ~ `surfaces.relief_from_uniforms` for a procedural part, else none
    With `cfg.reteach_per_stiffness` the offset is then re-taught for the stiffness drawn
    (`reteach_for_stiffness`).
    """
    k_lo, k_hi = cfg.stiffness_range_n_per_m
    mu_lo, mu_hi = cfg.friction_range
    f_lo, f_hi = cfg.target_force_range_n
    bias_scale = xp.asarray(WRENCH_SCALE) * cfg.sensor_bias_range_n
    if part is None:
        part = xp.sum(u[10] >= consts.part_cdf[:-1]).astype(xp.int32)
    params = EpisodeParams(
        offset_m=(2 * u[0] - 1) * cfg.initial_offset_range_m,
        stiffness_n_per_m=xp.exp(xp.log(k_lo) + u[1] * (xp.log(k_hi) - xp.log(k_lo))),
        friction=mu_lo + u[2] * (mu_hi - mu_lo),
        target_force_n=f_lo + u[3] * (f_hi - f_lo),
        sensor_bias=(2 * u[4:10] - 1) * bias_scale,
        part=part,
        relief=procedural_relief(u[11:], cfg, xp) * consts.procedural[part],
    )
    return reteach_for_stiffness(params, consts, cfg, xp) if cfg.reteach_per_stiffness else params


def sensor_from_uniforms(params: EpisodeParams, u, cfg: CellConfig, xp) -> EpisodeParams:
    """`params` with the sensor's delay and drift drawn from `NUM_SENSOR_UNIFORMS` uniforms:

      sensor_delay_steps ~ uniform over the integers of sensor_delay_range_steps
      sensor_drift       ~ U(-sensor_drift_range_n_per_s, +) per force component, that times
                           0.01 m for the torque components
    """
    lo, hi = cfg.sensor_delay_range_steps
    delay = xp.minimum(lo + xp.floor(u[0] * (hi - lo + 1)), hi).astype(xp.int32)
    scale = xp.asarray(WRENCH_SCALE) * cfg.sensor_drift_range_n_per_s
    return params._replace(sensor_delay_steps=delay, sensor_drift=(2 * u[1:7] - 1) * scale)


def reteach_for_stiffness(params: EpisodeParams, consts, cfg: CellConfig, xp) -> EpisodeParams:
    """The episode re-taught for its own stiffness: it starts where a controller can hold the
    force on any part from 300 to 30,000 N/m.

    The head starts touching the undeformed surface, pressed by that part's indentation
    F_target / k plus the episode's offset scaled to the same force disturbance as at the
    nominal stiffness (x min(1, k_nominal / k)). Without this a stiff part starts far past the
    safety limit: the press taught for the nominal part (F_target / k_nominal) and, on a curved
    part, the taught chord's start a few mm below the surface, are each over 100 N at
    30,000 N/m. Used by the sweep (`episodes.at_stiffnesses`) and, with
    `cfg.reteach_per_stiffness`, by every episode drawn.
    """
    k, k_nom = params.stiffness_n_per_m, cfg.stiffness_nominal_n_per_m
    part = xp.asarray(params.part).astype(xp.int32)  # a drawn numpy index may be an int
    depth = episode_path(consts, params._replace(part=part), xp).start_depth_m
    reteach = cfg.target_force_n / k - cfg.target_force_n / k_nom
    offset = reteach - depth + params.offset_m * xp.minimum(1.0, k_nom / k)
    return params._replace(offset_m=offset)


def procedural_relief(u, cfg: CellConfig, xp):
    """A procedural part's relief (NUM_RELIEF_TERMS, 4) from `surfaces.RELIEF_UNIFORMS` draws,
    within the config's relief and curvature limits (`surfaces.relief_from_uniforms`)."""
    import numpy as np

    pc = cfg.procedural
    centre = np.asarray(surfaces.PART_CENTRE_XY_M)
    start_x = float(surfaces.procedural_path(centre, cfg.procedural_swing_m, pc.min_radius_m,
                                             cfg.episode_travel_m, np)[0, 0])
    return surfaces.relief_from_uniforms(
        u, centre, np.array([pc.extent_x_m / 2, pc.extent_y_m / 2]), pc.max_relief_m,
        pc.min_radius_m, cfg.procedural_swing_m, start_x, xp)


def mount_damping(stiffness_n_per_m, mount_mass_kg, cfg: CellConfig, xp):
    """Damping of the workpiece's slide (N s/m) for the configured damping ratio."""
    return 2.0 * cfg.workpiece_damping_ratio * xp.sqrt(stiffness_n_per_m * mount_mass_kg)


# ---------------------------------------------------------------------------------------------
# TAUGHT PATH


def path_point(waypoints_m, cum_arc_m, arc_m, xp):
    """TCP position (3,) on the taught path at arc length `arc_m` (m), clamped at its ends:
    linear along the chord that holds it.

    Args:
      waypoints_m: (N, 3) waypoints (m); cum_arc_m: (N,) arc length at each waypoint (m),
        increasing; arc_m: a scalar (m).
    """
    arc = xp.clip(arc_m, cum_arc_m[..., 0], cum_arc_m[..., -1])
    # the chord's index: how many interior waypoints lie at or before the arc
    chord = xp.sum(arc[..., None] >= cum_arc_m[..., 1:-1], axis=-1)[..., None]
    a0 = xp.take_along_axis(cum_arc_m, chord, axis=-1)
    a1 = xp.take_along_axis(cum_arc_m, chord + 1, axis=-1)
    p0 = xp.take_along_axis(waypoints_m, chord[..., None], axis=-2)[..., 0, :]
    p1 = xp.take_along_axis(waypoints_m, chord[..., None] + 1, axis=-2)[..., 0, :]
    t = (arc[..., None] - a0) / xp.maximum(a1 - a0, 1e-12)
    return p0 + t * (p1 - p0)


def tcp_target(waypoints_m, cum_arc_m, arc_m, press_m, xp):
    """Commanded TCP position (3,): the path point pushed `press_m` (m) along the tool (-world z)."""
    point = path_point(waypoints_m, cum_arc_m, arc_m, xp)
    return point - xp.asarray([0.0, 0.0, 1.0]) * xp.asarray(press_m)[..., None]


def touch_tcp_z(consts, params: EpisodeParams, x_m, y_m, xp):
    """World z of the TCP with the head just touching the episode's undeformed part (m)."""
    return surfaces.touch_tcp_z(consts.bank, params.part, params.relief, x_m, y_m,
                                consts.head_radius_m, xp)


def episode_path(consts, params: EpisodeParams, xp) -> Path:
    """The taught path on the episode's part: its waypoints' (x, y) with z on the surface."""
    return _path_and_start_contact(consts, params, xp)[0]


def _path_and_start_contact(consts, params: EpisodeParams, xp):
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
    return Path(waypoints, cum_arc, start_arc, depth), point, normal


def plate_frames(consts, state: "ControlState", mount_q_m, cfg: CellConfig, xp):
    """Poses of the contact plate for the physics substeps of the current control period:
    positions (n, 3), quaternions (n, 4) and normals (n, 3), world, n = cfg.substeps.

    The plate is the tangent plane of the undeformed part at the point whose normal passes
    through the head's centre. That point is solved at the period's end (`plate_at`); its
    start is the previous period's end, held in `state`. The substeps interpolate between
    them, linearly in position and in normal. Over the 0.4 mm a period travels this stays
    within curvature x (0.2 mm)^2 / 2 of the exact tangent planes (0.4 um at the smallest
    radius allowed, 50 mm), at a tenth of the cost of solving every substep. The last row is
    the period's end, the next period's start.
    """
    end_point, end_normal = plate_at(consts, state, 1.0, mount_q_m, cfg, xp)
    frac = (xp.arange(cfg.substeps) + 1.0)[:, None] / cfg.substeps
    start_point, start_normal = state.plate_point[..., None, :], state.plate_normal[..., None, :]
    point = start_point + frac * (end_point[..., None, :] - start_point)
    normal = start_normal + frac * (end_normal[..., None, :] - start_normal)
    normal = normal / xp.sqrt(xp.sum(normal * normal, axis=-1, keepdims=True))
    return point, surfaces.plate_quaternion(normal, xp), normal


def plate_at(consts, state: "ControlState", frac, mount_q_m, cfg: CellConfig, xp):
    """(point (3,), normal (3,)) of the plate at fraction `frac` of the current control period
    (0: its start). The head centre's (x, y) is the commanded one (the tool stays vertical,
    so it is the path point); `mount_q_m` is the mount's deflection along the normal (m,
    negative when pressed)."""
    path = state.path
    arc = path.start_arc_m + cfg.feed_speed_m_per_s * cfg.control_period_s * (state.step + frac)
    centre = path_point(path.waypoints_m, path.cum_arc_m, arc, xp)[..., :2]
    return surfaces.contact_point(consts.bank, state.params.part, state.params.relief, centre,
                                  consts.head_radius_m + mount_q_m, xp)


# ---------------------------------------------------------------------------------------------
# SENSING


def compensate_gravity(force_n, torque_nm, site_rot, tool_mass_kg, tool_com_site_m, xp):
    """Gravity-compensated wrench (the paper's eq. 1).

    The sensor reads the tool's weight as if the tool pulled on it: F_g = -m R^T g, and that
    weight acting at the tool's centre of mass c adds T_g = c x F_g. Both are subtracted.

    Args:
      force_n, torque_nm: (3,) measured wrench in the sensor frame (N, N m).
      site_rot: (3, 3) rotation of the sensor frame in the world.
      tool_mass_kg: mass below the sensor; tool_com_site_m: (3,) its centre of mass in the
        sensor frame (m).
    Returns:
      (force_n, torque_nm), each (3,), with the tool's weight removed.
    """
    gravity_world = xp.asarray([0.0, 0.0, -GRAVITY_M_PER_S2])
    weight_site = -tool_mass_kg * to_frame(site_rot, gravity_world)
    return force_n - weight_site, torque_nm - xp.cross(tool_com_site_m, weight_site)


def to_frame(rot, vector_world):
    """A world vector (3,) in the frame of rotation `rot` (3, 3): rot^T v."""
    return (vector_world[..., None, :] @ rot)[..., 0, :]


def normalised_wrench(force_n, torque_nm, cfg: CellConfig, xp):
    """The wrench over (F_max, T_max), clipped to [-1, 1] (eq. 11): (6,)."""
    wrench = xp.concatenate([force_n / cfg.force_limit_n, torque_nm / cfg.torque_limit_nm],
                            axis=-1)
    return xp.clip(wrench, -1.0, 1.0)


def observe(wrench, state: "ControlState", cfg: CellConfig, xp):
    """The observation of a normalised wrench (6,); `state` already holds it in its history.

    "paper" mode: the wrench (6,). "extended" mode: (8,), adding the target force over F_max
    and the previous action. "history" mode: (7 H,), `cfg.observation_layout`: this wrench and
    the H - 1 before it, newest first, then the last H actions, newest first (zeros before the
    episode began). With `cfg.path_preview_steps` = P > 0, every mode ends with the P + 1
    numbers of `path_preview`; with `cfg.observe_sensor_delay`, then with the sensor's delay
    over `MAX_SENSOR_DELAY_STEPS`.
    """
    if cfg.observation_mode == "paper":
        parts = [wrench]
    elif cfg.observation_mode == "extended":
        target = state.params.target_force_n / cfg.force_limit_n
        parts = [wrench, xp.stack(xp.broadcast_arrays(target, state.prev_action), axis=-1)]
    else:
        wrenches = state.wrench_history
        parts = [wrenches.reshape(wrenches.shape[:-2] + (-1,)), state.action_history]
    if cfg.path_preview_steps:
        parts.append(path_preview(state, cfg, xp))
    if cfg.observe_sensor_delay:
        delay = state.params.sensor_delay_steps / MAX_SENSOR_DELAY_STEPS
        parts.append(xp.broadcast_to(xp.asarray(delay, dtype=wrench.dtype)[..., None],
                                     wrench.shape[:-1] + (1,)))
    return xp.concatenate(parts, axis=-1)


def path_preview(state: "ControlState", cfg: CellConfig, xp):
    """(P + 1,) the taught path's world-z motion (m, + up) over the control period just done
    and over each of the next P = `cfg.path_preview_steps`, over dz_max.

    Entry j + 1 covers the period from `state.step + j` to `state.step + j + 1` control steps
    into the episode: entry 1 is the period the next action acts in (`joint_command` targets
    the arc one period on). On a straight chord the entries are equal; at a waypoint they step,
    as the force will unless the press steps with them.
    """
    path = state.path
    step = xp.asarray(state.step, dtype=path.cum_arc_m.dtype)
    per_period_m = cfg.feed_speed_m_per_s * cfg.control_period_s
    z = [path_point(path.waypoints_m, path.cum_arc_m,
                    path.start_arc_m + per_period_m * (step + j), xp)[..., 2]
         for j in range(-1, cfg.path_preview_steps + 1)]
    return xp.stack([b - a for a, b in zip(z[:-1], z[1:])], axis=-1) / cfg.dz_max_m


def push_newest(history, value, item_ndim, xp):
    """`history` (H,) + item shape (`item_ndim` axes) with `value` (item shape) in front and
    the oldest entry dropped; H may be 0."""
    axis = history.ndim - 1 - item_ndim
    value = xp.broadcast_to(xp.expand_dims(value, axis),
                            history.shape[:axis] + (1,) + history.shape[axis + 1:])
    newest_first = xp.concatenate([value, history], axis=axis)
    return newest_first[(Ellipsis, slice(0, history.shape[axis])) + (slice(None),) * item_ndim]


# ---------------------------------------------------------------------------------------------
# REWARD


def reward_terms(normal_force_n, target_force_n, terminated, steps_left, action_change,
                 cfg: CellConfig, xp) -> Dict[str, object]:
    """Unscaled named reward terms.

    force_error: -|F_n - F_target| / F_target (eq. 12, normalised by the target), floored at
      -max_step_penalty so a wild state cannot swamp the return.
    termination: -max_step_penalty for every step the early end forfeits, so that ending an
      episode is never better than staying in it.
    action_rate: -(a_t - a_(t-1))^2, `action_change` squared (action units, a in [-1, 1]).
    force_precision: exp(-((F_n - F_target) / precision_width_n)^2), in (0, 1]; 0 for a
      non-finite force.
    """
    error = xp.abs(normal_force_n - target_force_n) / target_force_n
    force_error = -xp.minimum(error, cfg.max_step_penalty)
    force_error = xp.where(xp.isfinite(force_error), force_error, -cfg.max_step_penalty)
    termination = -cfg.max_step_penalty * steps_left * terminated
    precision = xp.exp(-xp.square((normal_force_n - target_force_n) / cfg.precision_width_n))
    return {"force_error": force_error, "termination": termination,
            "action_rate": -xp.square(action_change),
            "force_precision": xp.where(xp.isfinite(precision), precision, 0.0)}


def total_reward(terms: Dict[str, object], cfg: CellConfig):
    """The weighted sum of the named terms: the one place where weights are applied."""
    scales = cfg.reward_scale_map
    return sum(scales[name] * value for name, value in terms.items())


# ---------------------------------------------------------------------------------------------
# INVERSE KINEMATICS


def orientation_error(rot, rot_des, xp):
    """Rotation-vector-like error (3,) taking `rot` toward `rot_des` (both (3, 3), world)."""
    return 0.5 * sum(xp.cross(rot[..., :, i], rot_des[..., :, i]) for i in range(3))


def dls_ik(jac, pos_err_m, rot_err, q, q_home, damping, xp):
    """One damped-least-squares IK step with a null-space pull toward the home posture.

    Args:
      jac: (6, 7) TCP Jacobian (position rows, then rotation rows) over the arm joints.
      pos_err_m: (3,) target minus current TCP position (m); rot_err: (3,) orientation error.
      q, q_home: (7,) current and home joint positions (rad).
    Returns:
      (7,) joint position targets (rad).
    """
    err = xp.concatenate([pos_err_m, rot_err], axis=-1)
    jac_t = xp.swapaxes(jac, -1, -2)
    jjt = jac @ jac_t + (damping**2) * xp.eye(6)
    jac_pinv = jac_t @ xp.linalg.solve(jjt, xp.broadcast_to(xp.eye(6), jjt.shape))
    null = xp.eye(7) - jac_pinv @ jac
    return q + _apply(jac_pinv, err) + NULLSPACE_GAIN * _apply(null, q_home - q)


def _apply(matrix, vector):
    """matrix (m, n) times vector (n,)."""
    return (matrix @ vector[..., None])[..., 0]


# ---------------------------------------------------------------------------------------------
# ONE CONTROL STEP (engine-independent parts)


class ControlState(NamedTuple):
    """The controller-side state of one episode (scalars unless noted)."""

    step: object
    """Control steps taken so far."""
    press_m: object
    """Accumulated compensation u = sum of dz (m, + presses deeper)."""
    prev_action: object
    """The last action applied, clipped to [-1, 1] (0 before the first)."""
    action_change: object
    """That action less the one before it (the first action less 0)."""
    params: EpisodeParams
    path: Path
    plate_point: object
    """(3,) the contact plate's point at the current arc (world, m): the last period's end."""
    plate_normal: object
    """(3,) the plate's normal there (world, unit)."""
    wrench_history: object
    """(H, 6) the last H normalised wrench observations, newest first ("history" mode;
    H = 0 in the other modes)."""
    action_history: object
    """(H,) the last H actions, newest first."""
    sensor_buffer: object
    """(MAX_SENSOR_DELAY_STEPS + 1, 6) the sensor's last normalised readings, newest first:
    the observation carries the one `params.sensor_delay_steps` back."""


def initial_control_state(params: EpisodeParams, consts, cfg: CellConfig, xp) -> ControlState:
    """The state at an episode's start: its path on the part, and the plate at the path's
    start (for the undeformed part: the mount's deflection moves it by micrometres)."""
    h = cfg.history_length if cfg.observation_mode == "history" else 0
    batch = xp.shape(params.stiffness_n_per_m)
    path, point, normal = _path_and_start_contact(consts, params, xp)
    return ControlState(step=xp.zeros(batch, dtype=xp.int32), press_m=xp.zeros(batch),
                        prev_action=xp.zeros(batch), action_change=xp.zeros(batch),
                        params=params, path=path,
                        plate_point=point, plate_normal=normal,
                        wrench_history=xp.zeros(batch + (h, 6)),
                        action_history=xp.zeros(batch + (h,)),
                        sensor_buffer=xp.zeros(batch + (MAX_SENSOR_DELAY_STEPS + 1, 6)))


def initial_posture(consts, state: ControlState, xp):
    """(arm q (7,), workpiece slide q): the start posture and a mount pressed to just touch.

    The arm's posture is linearised in the TCP's height about the part's nominal start, which
    is accurate to micrometres over +-10 mm; the mount starts deflected by the initial
    indentation (the taught press, the offset, and how far the taught path's start lies below
    the surface: a chord's sagitta on a curved part), along the surface normal, so the
    contact starts at rest instead of with an impact.
    """
    params, path = state.params, state.path
    start = path_point(path.waypoints_m, path.cum_arc_m, path.start_arc_m, xp)
    q_arm = (consts.q_start[params.part] + consts.dq_dz[params.part]
             * (start[..., 2] - consts.start_z_m[params.part] - params.offset_m)[..., None])
    indentation = path.start_depth_m + consts.nominal_press_m + params.offset_m
    return q_arm, -xp.maximum(indentation * state.plate_normal[..., 2], 0.0)


def apply_action(state: ControlState, action, cfg: CellConfig, xp) -> ControlState:
    """Adds the compensation dz = clip(action, -1, 1) * dz_max to the normal coordinate."""
    a = xp.clip(action, -1.0, 1.0)
    return state._replace(press_m=state.press_m + a * cfg.dz_max_m, prev_action=a,
                          action_change=a - state.prev_action,
                          action_history=push_newest(state.action_history, a, 0, xp))


def joint_command(consts, state: ControlState, cfg: CellConfig, tcp_pos, tcp_rot, jac, q_cmd,
                  xp):
    """Arm joint targets (7,) for the next control period.

    The TCP target is one period further along the path, pressed by the taught indentation +
    the initial offset + the accumulated compensation. The IK works on the commanded posture
    only: `tcp_pos` (3,), `tcp_rot` (3, 3) and `jac` (6, 7) are the forward kinematics of the
    previous command `q_cmd` (7,), not of the measured posture, as a position-controlled robot's
    IK does. Feeding the measured, load-deflected posture back would cancel the servos'
    deflection every period and make the arm chatter against the workpiece.
    """
    path = state.path
    arc = path.start_arc_m + cfg.feed_speed_m_per_s * cfg.control_period_s * (state.step + 1)
    press = consts.nominal_press_m + state.params.offset_m + state.press_m
    target = tcp_target(path.waypoints_m, path.cum_arc_m, arc, press, xp)
    rot_err = orientation_error(tcp_rot, consts.rot_des, xp)
    q_next = dls_ik(jac, target - tcp_pos, rot_err, q_cmd, consts.q_start[state.params.part],
                    cfg.ik_damping, xp)
    return xp.clip(q_next, consts.ctrl_low, consts.ctrl_high)


def interpolate_command(q_prev, q_next, substep, cfg: CellConfig):
    """Joint target at physics substep `substep` (0-based) of a control period: linear from the
    previous command to the new one, as a robot's joint interpolator does. A step change would
    kick the stiff servos and ring through the contact."""
    frac = (substep + 1) / cfg.substeps
    return q_prev + frac * (q_next - q_prev)


def physics_finite(qpos, qvel, xp):
    """Whether the physics state (nq,), (nv,) is finite (a diverged simulation ends the
    episode)."""
    return xp.all(xp.isfinite(qpos), axis=-1) & xp.all(xp.isfinite(qvel), axis=-1)


def sensed_observation(force_c, torque_c, state: ControlState, noise, cfg: CellConfig, xp):
    """The observation of a compensated wrench (3,)+(3,) as the sensor reports it: with the
    episode's bias, drifted to this reading's time, and the step's noise (`noise`: (6,) unit
    Gaussian draws), `params.sensor_delay_steps` control periods late.

    An episode's first observation is that of a zero wrench: the sensor is read, tared, before
    the tool is loaded; the first loaded reading comes after the first control period (after
    the delay, with one). Returns (obs, state with this reading in its buffer and the
    delivered one in its wrench history).
    """
    scale = xp.asarray(WRENCH_SCALE) * cfg.sensor_noise_std_n
    params = state.params
    # The reading's time: `state.step` control periods into the episode (0 at the reset).
    time_s = xp.asarray(state.step, dtype=force_c.dtype)[..., None] * cfg.control_period_s
    measured = (xp.concatenate([force_c, torque_c], axis=-1) + params.sensor_bias
                + params.sensor_drift * time_s + noise * scale)
    reading = normalised_wrench(measured[..., :3], measured[..., 3:], cfg, xp)
    buffer = push_newest(state.sensor_buffer, reading, 1, xp)
    # The delayed entry by a one-hot sum: the same code for numpy and jax, any batch shape.
    pick = xp.arange(MAX_SENSOR_DELAY_STEPS + 1) == params.sensor_delay_steps[..., None]
    wrench = xp.sum(buffer * pick[..., None], axis=-2)
    state = state._replace(sensor_buffer=buffer,
                           wrench_history=push_newest(state.wrench_history, wrench, 1, xp))
    return observe(wrench, state, cfg, xp), state


PRIVILEGED_LAYOUT = ("log10(k/k_nominal)", "sensor_delay/max_delay", "Fx_true/F_max",
                     "Fy_true/F_max", "Fz_true/F_max", "Tx_true/T_max", "Ty_true/T_max",
                     "Tz_true/T_max", "(F_n - F_target)/F_target", "step/episode_steps")
"""What the critic alone is told under `ppo.privileged_critic`, after the policy's observation."""


def privileged_state(state: ControlState, true_wrench, force_error_n, cfg: CellConfig, xp):
    """What the simulator knows and the policy must infer (`PRIVILEGED_LAYOUT`), (..., 10).

    The critic of an asymmetric actor-critic reads it: the episode's stiffness and sensor
    delay, and the noise-free, undelayed, unbiased wrench and force error that the reward is
    computed from (the error bounded by max_step_penalty). The policy never sees it, so the
    exported controller needs nothing a real cell lacks.
    `true_wrench`: (..., 6) compensated (N, N m); `force_error_n`: (...) F_n - F_target (N).
    """
    params = state.params
    dtype = true_wrench.dtype
    log_k = xp.log10(params.stiffness_n_per_m / cfg.stiffness_nominal_n_per_m)
    delay = params.sensor_delay_steps / MAX_SENSOR_DELAY_STEPS
    # Bounded as the reward's term is, so one wild state cannot skew the critic's statistics.
    error = xp.clip(force_error_n / params.target_force_n, -cfg.max_step_penalty,
                    cfg.max_step_penalty)
    progress = state.step / cfg.episode_steps
    column = lambda v: xp.asarray(v, dtype=dtype)[..., None]  # noqa: E731
    wrench = normalised_wrench(true_wrench[..., :3], true_wrench[..., 3:], cfg, xp)
    return xp.concatenate([column(log_k), column(delay), wrench, column(error),
                           column(progress)], axis=-1)


def force_along_normal(force_c, site_rot, surface_normal, xp):
    """The force (N) with which the head presses along the surface normal (3,), world, from a
    compensated sensor-frame force (3,): positive when pressing. With the tool vertical on a
    flat part it is the sensor's z component."""
    return xp.sum(force_c * to_frame(site_rot, -surface_normal), axis=-1)


def finish_step(consts, state: ControlState, cfg: CellConfig, force_raw, torque_raw, site_rot,
                surface_normal, noise, physics_finite, xp):
    """Sensing, reward and termination after the physics of one control period.

    Args:
      force_raw, torque_raw: (3,) sensor readings (N, N m); site_rot: (3, 3).
      surface_normal: (3,) world normal of the part under the head at the period's end.
      noise: (6,) zero-mean unit Gaussian draws for the sensor noise.
      physics_finite: bool, whether qpos and qvel are finite.
    Returns:
      (state, obs, reward, terminated, done, terms, metrics): `terminated` is the early end
      (safety limit or non-finite state), `done` adds the time limit. obs and reward are
      finite whatever happened.
    """
    force_c, torque_c = compensate_gravity(force_raw, torque_raw, site_rot, consts.tool_mass_kg,
                                           consts.tool_com_site_m, xp)
    normal_force = force_along_normal(force_c, site_rot, surface_normal, xp)
    target = state.params.target_force_n
    step = state.step + 1
    obs, state = sensed_observation(force_c, torque_c, state._replace(step=step), noise, cfg,
                                    xp)
    finite = (physics_finite & xp.all(xp.isfinite(obs), axis=-1) & xp.isfinite(normal_force)
              & xp.all(xp.isfinite(state.sensor_buffer[..., 0, :]), axis=-1))
    obs = xp.where(finite[..., None], obs, 0.0)
    state = state._replace(
        wrench_history=xp.where(finite[..., None, None], state.wrench_history, 0.0),
        sensor_buffer=xp.where(finite[..., None, None], state.sensor_buffer, 0.0))
    terminated = (~finite) | (xp.abs(normal_force) > cfg.safety_force_n)
    steps_left = cfg.episode_steps - step
    terms = reward_terms(normal_force, target, terminated.astype(obs.dtype), steps_left,
                         state.action_change, cfg, xp)
    reward = total_reward(terms, cfg)
    done = terminated | (step >= cfg.episode_steps)
    normal_force = xp.where(finite, normal_force, 0.0)
    metrics = {
        "normal_force_n": normal_force,
        "force_error_n": xp.where(finite, normal_force - target, 0.0),
        "in_contact": (normal_force > 0.05 * target).astype(obs.dtype),
    }
    return state._replace(step=step), obs, reward, terminated, done, terms, metrics
