"""The control semantics of the cell, written once for numpy and for jax.numpy.

Each function takes the array module `xp` (`numpy` or `jax.numpy`), so the MJX environment and
the plain-MuJoCo twin run the very same code: path, gravity compensation (eq. 1), observation
(eq. 11), reward (eq. 12), episode randomisation and the damped-least-squares IK.

Frames: the sensor (and TCP) frame's z axis points along the tool, into the workpiece, so the
normal force is the compensated force's z component, positive when the head presses.
"""

from __future__ import annotations

from typing import Dict, NamedTuple

from grind_mjx.config import CellConfig

GRAVITY_M_PER_S2 = 9.81
NULLSPACE_GAIN = 0.1
"""Fraction of the posture error toward home corrected per control step in the IK's null space."""
NUM_UNIFORMS = 10
"""Uniform draws consumed by `episode_from_uniforms`."""


class EpisodeParams(NamedTuple):
    """What one episode's randomisation drew. Scalars, except `sensor_bias` (6,) (N, N m)."""

    offset_m: object
    """Initial normal offset from the taught contact start (m, + presses deeper)."""
    stiffness_n_per_m: object
    friction: object
    target_force_n: object
    sensor_bias: object


# ---------------------------------------------------------------------------------------------
# EPISODE RANDOMISATION


def episode_from_uniforms(u, cfg: CellConfig, xp) -> EpisodeParams:
    """Maps `NUM_UNIFORMS` draws from U[0, 1) to one episode's parameters.

    Distributions (all independent):
      offset_m          ~ U(-initial_offset_range_m, +initial_offset_range_m)
      stiffness_n_per_m ~ log-uniform over stiffness_range_n_per_m
      friction          ~ U(friction_range)
      target_force_n    ~ U(target_force_range_n)
      sensor_bias       ~ U(-sensor_bias_range_n, +) per force component, that times 0.01 m for
                          the torque components
    """
    k_lo, k_hi = cfg.stiffness_range_n_per_m
    mu_lo, mu_hi = cfg.friction_range
    f_lo, f_hi = cfg.target_force_range_n
    bias_scale = xp.asarray([1.0, 1.0, 1.0, 0.01, 0.01, 0.01]) * cfg.sensor_bias_range_n
    return EpisodeParams(
        offset_m=(2 * u[0] - 1) * cfg.initial_offset_range_m,
        stiffness_n_per_m=xp.exp(xp.log(k_lo) + u[1] * (xp.log(k_hi) - xp.log(k_lo))),
        friction=mu_lo + u[2] * (mu_hi - mu_lo),
        target_force_n=f_lo + u[3] * (f_hi - f_lo),
        sensor_bias=(2 * u[4:10] - 1) * bias_scale,
    )


def mount_damping(stiffness_n_per_m, mount_mass_kg, cfg: CellConfig, xp):
    """Damping of the workpiece's slide (N s/m) for the configured damping ratio."""
    return 2.0 * cfg.workpiece_damping_ratio * xp.sqrt(stiffness_n_per_m * mount_mass_kg)


# ---------------------------------------------------------------------------------------------
# TAUGHT PATH


def path_point(waypoints_m, cum_arc_m, arc_m, xp):
    """TCP position (3,) on the taught path at arc length `arc_m` (m), clamped at its ends.

    Args:
      waypoints_m: (N, 3) waypoints (m); cum_arc_m: (N,) arc length at each waypoint (m).
    """
    return xp.stack([xp.interp(arc_m, cum_arc_m, waypoints_m[:, i]) for i in range(3)])


def tcp_target(waypoints_m, cum_arc_m, arc_m, press_m, xp):
    """Commanded TCP position (3,): the path point pushed `press_m` (m) along the tool (-world z)."""
    point = path_point(waypoints_m, cum_arc_m, arc_m, xp)
    return point - xp.asarray([0.0, 0.0, 1.0]) * press_m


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
    weight_site = -tool_mass_kg * (site_rot.T @ gravity_world)
    return force_n - weight_site, torque_nm - xp.cross(tool_com_site_m, weight_site)


def normalised_wrench(force_n, torque_nm, cfg: CellConfig, xp):
    """The wrench over (F_max, T_max), clipped to [-1, 1] (eq. 11): (6,)."""
    wrench = xp.concatenate([force_n / cfg.force_limit_n, torque_nm / cfg.torque_limit_nm])
    return xp.clip(wrench, -1.0, 1.0)


def observe(wrench, state: "ControlState", cfg: CellConfig, xp):
    """The observation of a normalised wrench (6,); `state` already holds it in its history.

    "paper" mode: the wrench (6,). "extended" mode: (8,), adding the target force over F_max
    and the previous action. "history" mode: (7 H,), `cfg.observation_layout`: this wrench and
    the H - 1 before it, newest first, then the last H actions, newest first (zeros before the
    episode began).
    """
    if cfg.observation_mode == "paper":
        return wrench
    if cfg.observation_mode == "extended":
        extra = xp.stack([state.params.target_force_n / cfg.force_limit_n, state.prev_action])
        return xp.concatenate([wrench, extra])
    return xp.concatenate([state.wrench_history.reshape(-1), state.action_history])


def push_newest(history, value, xp):
    """`history` (H, ...) with `value` in front and the oldest entry dropped; H may be 0."""
    return xp.concatenate([xp.reshape(value, (1,) + history.shape[1:]), history[:-1]])[
        :history.shape[0]]


# ---------------------------------------------------------------------------------------------
# REWARD


REWARD_TERMS = ("force_error", "termination")


def reward_terms(normal_force_n, target_force_n, terminated, steps_left, cfg: CellConfig,
                 xp) -> Dict[str, object]:
    """Unscaled named reward terms.

    force_error: -|F_n - F_target| / F_target (eq. 12, normalised by the target), floored at
      -max_step_penalty so a wild state cannot swamp the return.
    termination: -max_step_penalty for every step the early end forfeits, so that ending an
      episode is never better than staying in it.
    """
    error = xp.abs(normal_force_n - target_force_n) / target_force_n
    force_error = -xp.minimum(error, cfg.max_step_penalty)
    force_error = xp.where(xp.isfinite(force_error), force_error, -cfg.max_step_penalty)
    termination = -cfg.max_step_penalty * steps_left * terminated
    return {"force_error": force_error, "termination": termination}


def total_reward(terms: Dict[str, object], cfg: CellConfig):
    """The weighted sum of the named terms: the one place where weights are applied."""
    scales = cfg.reward_scale_map
    return sum(scales[name] * value for name, value in terms.items())


# ---------------------------------------------------------------------------------------------
# INVERSE KINEMATICS


def orientation_error(rot, rot_des, xp):
    """Rotation-vector-like error (3,) taking `rot` toward `rot_des` (both (3, 3), world)."""
    return 0.5 * (xp.cross(rot[:, 0], rot_des[:, 0]) + xp.cross(rot[:, 1], rot_des[:, 1])
                  + xp.cross(rot[:, 2], rot_des[:, 2]))


def dls_ik(jac, pos_err_m, rot_err, q, q_home, damping, xp):
    """One damped-least-squares IK step with a null-space pull toward the home posture.

    Args:
      jac: (6, 7) TCP Jacobian (position rows, then rotation rows) over the arm joints.
      pos_err_m: (3,) target minus current TCP position (m); rot_err: (3,) orientation error.
      q, q_home: (7,) current and home joint positions (rad).
    Returns:
      (7,) joint position targets (rad).
    """
    err = xp.concatenate([pos_err_m, rot_err])
    jjt = jac @ jac.T + (damping**2) * xp.eye(6)
    jac_pinv = jac.T @ xp.linalg.solve(jjt, xp.eye(6))
    null = xp.eye(7) - jac_pinv @ jac
    return q + jac_pinv @ err + NULLSPACE_GAIN * (null @ (q_home - q))


# ---------------------------------------------------------------------------------------------
# ONE CONTROL STEP (engine-independent parts)


class ControlState(NamedTuple):
    """The controller-side state of one episode (scalars unless noted)."""

    step: object
    """Control steps taken so far."""
    press_m: object
    """Accumulated compensation u = sum of dz (m, + presses deeper)."""
    prev_action: object
    params: EpisodeParams
    wrench_history: object
    """(H, 6) the last H normalised wrench observations, newest first ("history" mode;
    H = 0 in the other modes)."""
    action_history: object
    """(H,) the last H actions, newest first."""


def initial_control_state(params: EpisodeParams, cfg: CellConfig, xp) -> ControlState:
    h = cfg.history_length if cfg.observation_mode == "history" else 0
    return ControlState(step=xp.asarray(0, dtype=xp.int32), press_m=xp.asarray(0.0),
                        prev_action=xp.asarray(0.0), params=params,
                        wrench_history=xp.zeros((h, 6)), action_history=xp.zeros((h,)))


def initial_posture(consts, params: EpisodeParams, xp):
    """(arm q (7,), workpiece slide q): the start posture and a mount pressed to just touch.

    The arm's posture is linearised about the nominal start, which is accurate to micrometres
    over +-10 mm; the mount starts deflected by the initial indentation (the taught press, the
    offset, and how far the taught path's start lies below the surface: a chord's sagitta on
    a curved part) so the contact starts at rest instead of with an impact.
    """
    q_arm = consts.q_home + consts.dq_per_press * params.offset_m
    indentation = consts.start_depth_m + consts.nominal_press_m + params.offset_m
    return q_arm, -xp.maximum(indentation, 0.0)


def apply_action(state: ControlState, action, cfg: CellConfig, xp) -> ControlState:
    """Adds the compensation dz = clip(action, -1, 1) * dz_max to the normal coordinate."""
    a = xp.clip(action, -1.0, 1.0)
    return state._replace(press_m=state.press_m + a * cfg.dz_max_m, prev_action=a,
                          action_history=push_newest(state.action_history, a, xp))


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
    arc = consts.start_arc_m + cfg.feed_speed_m_per_s * cfg.control_period_s * (state.step + 1)
    press = consts.nominal_press_m + state.params.offset_m + state.press_m
    target = tcp_target(consts.waypoints_m, consts.cum_arc_m, arc, press, xp)
    rot_err = orientation_error(tcp_rot, consts.rot_des, xp)
    q_next = dls_ik(jac, target - tcp_pos, rot_err, q_cmd, consts.q_home, cfg.ik_damping, xp)
    return xp.clip(q_next, consts.ctrl_low, consts.ctrl_high)


def interpolate_command(q_prev, q_next, substep, cfg: CellConfig):
    """Joint target at physics substep `substep` (0-based) of a control period: linear from the
    previous command to the new one, as a robot's joint interpolator does. A step change would
    kick the stiff servos and ring through the contact."""
    frac = (substep + 1) / cfg.substeps
    return q_prev + frac * (q_next - q_prev)


def physics_finite(qpos, qvel, xp):
    """Whether the physics state is finite (a diverged simulation ends the episode)."""
    return xp.all(xp.isfinite(qpos)) & xp.all(xp.isfinite(qvel))


def sensed_observation(force_c, torque_c, state: ControlState, noise, cfg: CellConfig, xp):
    """The observation of a compensated wrench (3,)+(3,) as the sensor reports it: with the
    episode's bias and the step's noise (`noise`: (6,) unit Gaussian draws).

    An episode's first observation is that of a zero wrench: the sensor is read, tared, before
    the tool is loaded; the first loaded reading comes after the first control period.
    Returns (obs, state with this reading entered in its wrench history).
    """
    scale = xp.asarray([1.0, 1.0, 1.0, 0.01, 0.01, 0.01]) * cfg.sensor_noise_std_n
    measured = xp.concatenate([force_c, torque_c]) + state.params.sensor_bias + noise * scale
    wrench = normalised_wrench(measured[:3], measured[3:], cfg, xp)
    state = state._replace(wrench_history=push_newest(state.wrench_history, wrench, xp))
    return observe(wrench, state, cfg, xp), state


def finish_step(consts, state: ControlState, cfg: CellConfig, force_raw, torque_raw, site_rot,
                noise, physics_finite, xp):
    """Sensing, reward and termination after the physics of one control period.

    Args:
      force_raw, torque_raw: (3,) sensor readings (N, N m); site_rot: (3, 3).
      noise: (6,) zero-mean unit Gaussian draws for the sensor noise.
      physics_finite: bool, whether qpos and qvel are finite.
    Returns:
      (state, obs, reward, terminated, done, terms, metrics): `terminated` is the early end
      (safety limit or non-finite state), `done` adds the time limit. obs and reward are
      finite whatever happened.
    """
    force_c, torque_c = compensate_gravity(force_raw, torque_raw, site_rot, consts.tool_mass_kg,
                                           consts.tool_com_site_m, xp)
    normal_force = force_c[2]
    target = state.params.target_force_n
    obs, state = sensed_observation(force_c, torque_c, state, noise, cfg, xp)
    finite = physics_finite & xp.all(xp.isfinite(obs)) & xp.isfinite(normal_force)
    obs = xp.where(finite, obs, 0.0)
    state = state._replace(wrench_history=xp.where(finite, state.wrench_history, 0.0))
    step = state.step + 1
    terminated = (~finite) | (xp.abs(normal_force) > cfg.safety_force_n)
    steps_left = cfg.episode_steps - step
    terms = reward_terms(normal_force, target, terminated.astype(obs.dtype), steps_left, cfg, xp)
    reward = total_reward(terms, cfg)
    done = terminated | (step >= cfg.episode_steps)
    normal_force = xp.where(finite, normal_force, 0.0)
    metrics = {
        "normal_force_n": normal_force,
        "force_error_n": xp.where(finite, normal_force - target, 0.0),
        "in_contact": (normal_force > 0.05 * target).astype(obs.dtype),
    }
    return state._replace(step=step), obs, reward, terminated, done, terms, metrics
