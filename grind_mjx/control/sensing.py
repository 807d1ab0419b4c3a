"""Sensing: gravity compensation (the paper's eq. 1), the sensor's bias, drift, noise and
delay, the observation (eq. 11) and what the privileged critic is told (numpy or jax.numpy)."""

from __future__ import annotations

import numpy as np

from grind_mjx.control import depth_schedule
from grind_mjx.control.geometry import cross, feed_speed_m_per_s, path_arc_m, path_point
from grind_mjx.control.state import ControlState
from grind_mjx.task import arrays
from grind_mjx.task.config import DEPTH_FORCE_ERROR_GAIN, MAX_SENSOR_DELAY_STEPS, CellConfig

GRAVITY_M_PER_S2 = 9.81


WRENCH_SCALE = (1.0, 1.0, 1.0, 0.01, 0.01, 0.01)
"""Per-component scale of a sensor error set in N: the forces as given, the torques x 0.01 m
(as the config's sensor fields say). Bias, drift and noise all use it."""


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
    return force_n - weight_site, torque_nm - cross(tool_com_site_m, weight_site, xp)


def to_frame(rot, vector_world):
    """A world vector (3,) in the frame of rotation `rot` (3, 3): rot^T v."""
    if isinstance(vector_world, np.ndarray) and vector_world.ndim == 1:  # numpy's own product
        return vector_world @ rot
    return (vector_world[..., None, :] @ rot)[..., 0, :]


def normalised_wrench(force_n, torque_nm, cfg: CellConfig, xp):
    """The wrench over (F_max, T_max), clipped to [-1, 1] (eq. 11): (6,)."""
    wrench = xp.concatenate([force_n / cfg.force_limit_n, torque_nm / cfg.torque_limit_nm],
                            axis=-1)
    return arrays.clip(wrench, -1.0, 1.0, xp)


def observe(wrench, state: ControlState, cfg: CellConfig, xp, into_part_sensor=None):
    """The observation of a normalised wrench (6,); `state` already holds it in its history.

    "paper" mode: the wrench (6,). "extended" mode: (8,), adding the target force over F_max
    and the previous action. "history" mode: (7 H,), `cfg.observation_layout`: this wrench and
    the H - 1 before it, newest first, then the last H actions, newest first (zeros before the
    episode began). With `cfg.path_preview_steps` = P > 0, every mode ends with the P + 1
    numbers of `path_preview`; with `cfg.observe_sensor_delay`, then with the sensor's delay
    over `MAX_SENSOR_DELAY_STEPS`; with `cfg.observe_feed_speed`, then with the feed speed of
    the coming period over `feed_speed_m_per_s`; with `cfg.observe_part_normal`, then with
    `part_normal_observation` of this wrench and `into_part_sensor`; with
    `cfg.removal.schedule_force`, then with the force for the target depth (`depth_schedule`)
    over the target force, for the coming period and the P after it; with
    `cfg.observe_depth_force_error`, then with `depth_force_error`.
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
    def column(value):  # one number per episode, as a last axis of 1
        return xp.broadcast_to(xp.asarray(value, dtype=wrench.dtype)[..., None],
                               wrench.shape[:-1] + (1,))

    if cfg.observe_sensor_delay:
        parts.append(column(state.params.sensor_delay_steps / MAX_SENSOR_DELAY_STEPS))
    if cfg.observe_feed_speed:
        periods = xp.asarray(state.step, dtype=wrench.dtype) + 1.0
        parts.append(column(feed_speed_m_per_s(periods, cfg, xp) / cfg.feed_speed_m_per_s))
    if cfg.observe_part_normal:
        normal = xp.asarray(part_normal_observation(wrench, into_part_sensor, xp),
                            dtype=wrench.dtype)
        parts.append(normal)
    if cfg.removal.schedule_force:
        preview = depth_schedule.force_preview(state.removal.force_target_n, state.step,
                                               state.params.target_force_n, cfg, xp)
        parts.append(xp.asarray(preview, dtype=wrench.dtype))
    if cfg.observe_depth_force_error:  # validated to come with observe_part_normal
        parts.append(column(depth_force_error(normal[..., 2], state, cfg, xp)))
    return xp.concatenate(parts, axis=-1)


def depth_force_error(normal_force_over_f_max, state: ControlState, cfg: CellConfig, xp):
    """(...,): tanh(DEPTH_FORCE_ERROR_GAIN (F_n / F* - 1)), F_n (N) the reading's force along
    the part's normal, given over F_max (`part_normal_observation`'s last entry), F* the force
    for the depth (`depth_schedule`) of the period the reading closes, `state.step` periods
    into the episode. Before contact it reads tanh(-10), about -1."""
    force_n = normal_force_over_f_max * cfg.force_limit_n
    wanted_n = depth_schedule.scheduled_force_n(state.removal.force_target_n, state.step, xp)
    return xp.tanh(DEPTH_FORCE_ERROR_GAIN * (force_n / wanted_n - 1.0))


def part_normal_observation(wrench, into_part_sensor, xp):
    """(..., 3): the part's unit normal into it under the head in the sensor frame, its x and
    y, and the reading's force along it over F_max (the normalised force `wrench[..., :3]`
    dotted with the normal). `into_part_sensor` (..., 3): that normal. A cell has it from the
    part's model (its normal under the head) and the arm's forward kinematics (the sensor's
    orientation). None (the reset, before any contact): a part square to the tool, (0, 0, 1).

    On a sloping or curved part the sensor's z reads the normal force plus friction's share
    along the tool, about mu F_n sin(tilt): 3 % at mu 0.3 and 6 degrees. The depth follows
    the normal force (Preston's law).
    """
    if into_part_sensor is None:
        into_part_sensor = xp.zeros_like(wrench[..., :3]) + xp.asarray([0.0, 0.0, 1.0],
                                                                      dtype=wrench.dtype)
    force = (wrench[..., :3] * into_part_sensor).sum(axis=-1)
    return xp.concatenate([into_part_sensor[..., :2], force[..., None]], axis=-1)


def path_preview(state: ControlState, cfg: CellConfig, xp):
    """(P + 1,) the taught path's world-z motion (m, + up) over the control period just done
    and over each of the next P = `cfg.path_preview_steps`, over dz_max.

    Entry j + 1 covers the period from `state.step + j` to `state.step + j + 1` control steps
    into the episode: entry 1 is the period the next action acts in (`joint_command` targets
    the arc one period on). On a straight chord the entries are equal; at a waypoint they step,
    as the force will unless the press steps with them.
    """
    path = state.path
    step = xp.asarray(state.step, dtype=path.cum_arc_m.dtype)
    z = [path_point(path.waypoints_m, path.cum_arc_m,
                    path_arc_m(path.start_arc_m, step + j, cfg, xp), xp)[..., 2]
         for j in range(-1, cfg.path_preview_steps + 1)]
    return xp.stack([b - a for a, b in zip(z[:-1], z[1:])], axis=-1) / cfg.dz_max_m


def push_newest(history, value, item_ndim, xp):
    """`history` (H,) + item shape (`item_ndim` axes) with `value` (item shape) in front and
    the oldest entry dropped; H may be 0."""
    axis = history.ndim - 1 - item_ndim
    if xp is np and history.shape[axis]:  # the same entries, moved in place of concatenated
        out = np.empty(history.shape, np.result_type(history, value))
        out[(Ellipsis, slice(1, None)) + (slice(None),) * item_ndim] = history[
            (Ellipsis, slice(0, -1)) + (slice(None),) * item_ndim]
        out[(Ellipsis, 0) + (slice(None),) * item_ndim] = value
        return out
    shape = history.shape[:axis] + (1,) + history.shape[axis + 1:]
    value = xp.expand_dims(value, axis)
    if value.shape != shape:  # static shapes, in jax too: only a smaller batch broadcasts
        value = xp.broadcast_to(value, shape)
    newest_first = xp.concatenate([value, history], axis=axis)
    return newest_first[(Ellipsis, slice(0, history.shape[axis])) + (slice(None),) * item_ndim]


def _delayed(buffer, delay_steps, xp):
    """The reading `delay_steps` (int) periods old from a buffer (MAX_SENSOR_DELAY_STEPS + 1, 6),
    newest first."""
    if xp is np and buffer.ndim == 2:  # one episode: the entry itself (its older entries are
        # finite, as each was checked when it was the newest, so the one-hot sum adds zeros)
        return buffer[int(delay_steps)]
    # a one-hot sum: the same code for numpy and jax, any batch shape
    pick = xp.arange(MAX_SENSOR_DELAY_STEPS + 1) == delay_steps[..., None]
    return (buffer * pick[..., None]).sum(axis=-2)


def sensed_observation(force_c, torque_c, state: ControlState, noise, cfg: CellConfig, xp,
                       into_part_sensor=None):
    """The observation of a compensated wrench (3,)+(3,) as the sensor reports it: with the
    episode's bias, drifted to this reading's time, and the step's noise (`noise`: (6,) unit
    Gaussian draws), `params.sensor_delay_steps` control periods late. `into_part_sensor`:
    (3,) the part's normal into it under the head, in the sensor frame, for
    `cfg.observe_part_normal` (None at the reset).

    An episode's first observation is that of a zero wrench: the sensor is read, tared, before
    the tool is loaded; the first loaded reading comes after the first control period (after
    the delay, with one). Returns (obs, state with this reading in its buffer and the
    delivered one in its wrench history).
    """
    bias, drift, noise_n = sensor_errors(state, noise, cfg, xp, force_c.dtype)
    measured = xp.concatenate([force_c, torque_c], axis=-1) + bias + drift + noise_n
    reading = normalised_wrench(measured[..., :3], measured[..., 3:], cfg, xp)
    buffer = push_newest(state.sensor_buffer, reading, 1, xp)
    wrench = _delayed(buffer, state.params.sensor_delay_steps, xp)
    state = state._replace(sensor_buffer=buffer,
                           wrench_history=push_newest(state.wrench_history, wrench, 1, xp))
    return observe(wrench, state, cfg, xp, into_part_sensor), state


def sensor_errors(state: ControlState, noise, cfg: CellConfig, xp, dtype=np.float64):
    """The three errors (6,) each (N, N m) that the sensor adds to a reading taken
    `state.step` control periods into the episode (0 at the reset): the episode's bias, its
    drift by then, and the noise of the unit draws `noise` (6,) scaled by `WRENCH_SCALE` x
    `sensor_noise_std_n`. A reading is the wrench + bias + drift + noise, in that order."""
    scale = xp.asarray(WRENCH_SCALE) * cfg.sensor_noise_std_n
    params = state.params
    time_s = xp.asarray(state.step, dtype=dtype)[..., None] * cfg.control_period_s
    return params.sensor_bias, params.sensor_drift * time_s, noise * scale


def force_along_normal(force_c, site_rot, surface_normal, xp):
    """The force (N) with which the head presses along the surface normal (3,), world, from a
    compensated sensor-frame force (3,): positive when pressing. With the tool vertical on a
    flat part it is the sensor's z component."""
    return (force_c * to_frame(site_rot, -surface_normal)).sum(axis=-1)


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
