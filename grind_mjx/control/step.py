"""One control step, the engine-independent parts: the episode's start, the action, the joint
command, and the sensing, reward and termination after the physics (numpy or jax.numpy)."""

from __future__ import annotations

from grind_mjx.control import depth_schedule
from grind_mjx.control import removal as removal_model
from grind_mjx.control.geometry import (dls_ik, feed_speed_m_per_s, orientation_error,
                                        path_and_start_contact, path_arc_m, path_point,
                                        tcp_target, tool_rotation_at)
from grind_mjx.control.tool_pose import tool_estimate
from grind_mjx.control.reward import reward_terms, total_reward
from grind_mjx.control.sensing import (compensate_gravity, force_along_normal, push_newest,
                                       sensed_observation, to_frame)
from grind_mjx.control.state import ControlState, EpisodeParams
from grind_mjx.task import arrays, surfaces
from grind_mjx.task.config import APPROACH_CONTACT_FRACTION, MAX_SENSOR_DELAY_STEPS, CellConfig

def mount_damping(stiffness_n_per_m, mount_mass_kg, cfg: CellConfig, xp):
    """Damping of the workpiece's slide (N s/m) for the configured damping ratio."""
    return 2.0 * cfg.workpiece_damping_ratio * xp.sqrt(stiffness_n_per_m * mount_mass_kg)


def arm_fields(params: EpisodeParams, kp, kv, damping, xp):
    """The episode's arm servos' stiffness kp and damping kv (n,) and joint damping (n,), from
    the arm's as built (`arm_from_uniforms`; a None scale is 1); with a leading batch axis
    for batched params.
    A position servo's force is kp (ctrl - q) - kv qdot: MuJoCo's gainprm[0] = kp,
    biasprm[1] = -kp, biasprm[2] = -kv."""
    def scale(value):
        return 1.0 if value is None else xp.asarray(value)[..., None]

    gain = scale(params.arm_gain_scale)
    return kp * gain, kv * gain, damping * scale(params.arm_damping_scale)


def initial_control_state(params: EpisodeParams, consts, cfg: CellConfig, xp) -> ControlState:
    """The state at an episode's start: its path on the part, and the plate at the path's
    start (for the undeformed part: the mount's deflection moves it by micrometres)."""
    h = cfg.history_length if cfg.observation_mode == "history" else 0
    batch = xp.shape(params.stiffness_n_per_m)
    path, point, normal = path_and_start_contact(consts, params, xp)
    schedule = (depth_schedule.force_schedule_n(consts, params, path, cfg, xp)
                if cfg.removal.schedule_force else None)
    removal = (removal_model.initial_removal_state(batch, consts.removal_cells_m.shape, xp,
                                                   schedule)
               if cfg.removal.enabled else None)
    return ControlState(step=xp.zeros(batch, dtype=xp.int32), press_m=xp.zeros(batch),
                        prev_action=xp.zeros(batch), action_change=xp.zeros(batch),
                        params=params, path=path,
                        plate_point=point, plate_normal=normal,
                        wrench_history=xp.zeros(batch + (h, 6)),
                        action_history=xp.zeros(batch + (h,)),
                        sensor_buffer=xp.zeros(batch + (MAX_SENSOR_DELAY_STEPS + 1, 6)),
                        removal=removal,
                        landed=(xp.zeros(batch, dtype=bool) if cfg.approach_speed_m_per_s
                                else None))


def initial_posture(consts, state: ControlState, cfg: CellConfig, xp):
    """(arm q (n,), workpiece slide q): the start posture and a mount pressed to just touch.

    The arm's posture is linearised in the TCP's height about the part's nominal start, which
    is accurate to micrometres over +-10 mm, and with the tool along the normal in the press
    along the tool; the mount starts deflected by the initial indentation (the taught press,
    the offset, and how far the taught path's start lies below the surface: a chord's sagitta
    on a curved part), along the surface normal, so the contact starts at rest instead of
    with an impact. With fixture error the part's surface has moved along its normal by
    (p_fixture - p_taught) . n at the start, which adds to the indentation.
    """
    params, path = state.params, state.path
    start = path_point(path.waypoints_m, path.cum_arc_m, path.start_arc_m, xp)
    rise = start[..., 2] - consts.start_z_m[params.part]
    if cfg.tool_axis == "vertical":
        q_arm = (consts.q_start[params.part] + consts.dq_dz[params.part]
                 * (rise - params.offset_m)[..., None])
        indentation = (path.start_depth_m + consts.nominal_press_m
                       + params.offset_m) * state.plate_normal[..., 2]
    else:  # the press along the tool, square to the part
        q_arm = (consts.q_start[params.part] + consts.dq_dz[params.part] * rise[..., None]
                 + consts.dq_dpress[params.part] * xp.asarray(params.offset_m)[..., None])
        indentation = (path.start_depth_m * state.plate_normal[..., 2] + consts.nominal_press_m
                       + params.offset_m)
    if params.fixture_rot is not None:
        taught, _ = surfaces.contact_point(consts.bank, params.part, params.relief,
                                           start[..., :2], consts.head_radius_m, xp)
        indentation = indentation + ((state.plate_point - taught)
                                     * state.plate_normal).sum(axis=-1)
    return q_arm, -xp.maximum(indentation, 0.0)


def applied_action(state: ControlState, action, cfg: CellConfig, xp):
    """The action the coming period applies (before clipping): the controller's `action`, or
    during a guarded approach (`state.landed` False) the approach's press,
    `approach_speed_m_per_s` over a period in units of dz_max, whatever the controller asked.
    What the engines' traces record as "action"."""
    if state.landed is None:
        return action
    approach = min(cfg.approach_speed_m_per_s * cfg.control_period_s / cfg.dz_max_m, 1.0)
    return xp.where(state.landed, action, approach)


def apply_action(state: ControlState, action, cfg: CellConfig, xp) -> ControlState:
    """Adds the compensation dz = clip(`applied_action`, -1, 1) * dz_max to the normal
    coordinate; the histories and `prev_action` record that action."""
    a = arrays.clip(applied_action(state, action, cfg, xp), -1.0, 1.0, xp)
    return state._replace(press_m=state.press_m + a * cfg.dz_max_m, prev_action=a,
                          action_change=a - state.prev_action,
                          action_history=push_newest(state.action_history, a, 0, xp))


def tcp_command(consts, state: ControlState, cfg: CellConfig, xp, surface=None):
    """The commanded TCP pose for the next control period: (position (3,), rotation (3, 3)),
    world. The position is one period further along the path, pressed by the taught
    indentation + the initial offset + the accumulated compensation, along the tool;
    `surface`: the twin's `ScalarSurface` for the tool's orientation along the normal, or
    None. What a robot is commanded (`grind_mjx.deploy`)."""
    path = state.path
    arc = path_arc_m(path.start_arc_m, state.step + 1, cfg, xp)
    press = consts.nominal_press_m + state.params.offset_m + state.press_m
    rot_des = tool_rotation_at(consts, state.params, path, arc, cfg, xp, surface)
    axis = None if cfg.tool_axis == "vertical" else rot_des[..., :, 2]
    target = tcp_target(path.waypoints_m, path.cum_arc_m, arc, press, xp, axis,
                        consts.head_radius_m)
    return target, rot_des


def pose_ik(consts, part, target, rot_des, cfg: CellConfig, tcp_pos, tcp_rot, jac, q_cmd, xp):
    """Arm joint targets (n,) that take the TCP from the forward kinematics of the previous
    command `q_cmd` (n,) (`tcp_pos` (3,), `tcp_rot` (3, 3), `jac` (6, n)) toward the pose
    (`target` (3,), `rot_des` (3, 3)): one damped-least-squares step pulled toward the part's
    start posture, clipped to the joints' control range."""
    rot_err = orientation_error(tcp_rot, rot_des, xp)
    q_next = dls_ik(jac, target - tcp_pos, rot_err, q_cmd, consts.q_start[part],
                    cfg.ik_damping, xp)
    return arrays.clip(q_next, consts.ctrl_low, consts.ctrl_high, xp)


def joint_command(consts, state: ControlState, cfg: CellConfig, tcp_pos, tcp_rot, jac, q_cmd,
                  xp, surface=None):
    """Arm joint targets (n,) for the next control period: `pose_ik` toward `tcp_command`.

    The IK works on the commanded posture only: `tcp_pos` (3,), `tcp_rot` (3, 3) and `jac`
    (6, n) are the forward kinematics of the previous command `q_cmd` (n,), not of the
    measured posture, as a position-controlled robot's IK does. Feeding the measured,
    load-deflected posture back would cancel the servos' deflection every period and make the
    arm chatter against the workpiece. `surface`: as `tcp_command`'s.
    """
    target, rot_des = tcp_command(consts, state, cfg, xp, surface)
    return pose_ik(consts, state.params.part, target, rot_des, cfg, tcp_pos, tcp_rot, jac,
                   q_cmd, xp)


def interpolate_command(q_prev, q_next, substep, cfg: CellConfig):
    """Joint target at physics substep `substep` (0-based) of a control period: linear from the
    previous command to the new one, as a robot's joint interpolator does. A step change would
    kick the stiff servos and ring through the contact."""
    frac = (substep + 1) / cfg.substeps
    return q_prev + frac * (q_next - q_prev)


def physics_finite(qpos, qvel, xp):
    """Whether the physics state (nq,), (nv,) is finite (a diverged simulation ends the
    episode)."""
    return arrays.all_last(xp.isfinite(qpos), xp) & arrays.all_last(xp.isfinite(qvel), xp)


def finish_step(consts, state: ControlState, cfg: CellConfig, force_raw, torque_raw, site_rot,
                surface_normal, noise, physics_finite, xp, period_start=None, compensated=None):
    """Sensing, reward, termination and removal after the physics of one control period.

    Args:
      force_raw, torque_raw: (3,) sensor readings (N, N m); site_rot: (3, 3).
      surface_normal: (3,) world normal of the part under the head at the period's end.
      noise: (6,) zero-mean unit Gaussian draws for the sensor noise.
      physics_finite: bool, whether qpos and qvel are finite.
      period_start: with removal on, (point (3,), normal (3,)) of the contact plate at the
        period's start; `state.plate_point` and `plate_normal` are its end.
      compensated: None, or (force (3,), torque (3,)), `compensate_gravity` of the raw
        readings where the caller has it already (the twin, which records it).
    Returns:
      (state, obs, reward, terminated, done, terms, metrics): `terminated` is the early end
      (safety limit or non-finite state), `done` adds the time limit. obs and reward are
      finite whatever happened.
    """
    if compensated is None:
        compensated = compensate_gravity(force_raw, torque_raw, site_rot,
                                         *tool_estimate(consts, state.params), xp)
    force_c, torque_c = compensated
    normal_force = force_along_normal(force_c, site_rot, surface_normal, xp)
    target = state.params.target_force_n
    step = state.step + 1
    # the part's normal into it in the sensor frame, for the observation that reads it
    into_part = to_frame(site_rot, -surface_normal) if cfg.observe_part_normal else None
    obs, state = sensed_observation(force_c, torque_c, state._replace(step=step), noise, cfg,
                                    xp, into_part)
    finite = (physics_finite & arrays.all_last(xp.isfinite(obs), xp) & xp.isfinite(normal_force)
              & arrays.all_last(xp.isfinite(state.sensor_buffer[..., 0, :]), xp))
    obs = xp.where(finite[..., None], obs, 0.0)
    state = state._replace(
        wrench_history=xp.where(finite[..., None, None], state.wrench_history, 0.0),
        sensor_buffer=xp.where(finite[..., None, None], state.sensor_buffer, 0.0))
    terminated = (~finite) | (xp.abs(normal_force) > cfg.safety_force_n)
    steps_left = cfg.episode_steps - step
    removal_terms = None
    if state.removal is not None:
        periods = xp.asarray(step, dtype=normal_force.dtype)
        removal = removal_model.remove(
            state.removal, consts.removal_origin_xy_m[state.params.part],
            consts.removal_window_m.shape, period_start[0], state.plate_point, period_start[1],
            state.plate_normal, xp.where(finite, normal_force, 0.0),
            feed_speed_m_per_s(periods, cfg, xp), cfg, consts.head_radius_m, xp)
        state = state._replace(removal=removal)
        travelled = path_arc_m(0.0, periods, cfg, xp)
        removal_terms = {
            "depth_error": removal_model.depth_error(removal, travelled, target, cfg,
                                                     consts.head_radius_m, xp),
            "overcut": removal_model.overcut(removal, target, cfg, consts.head_radius_m, xp)}
    reward_target = target  # or the force that leaves the target depth in this period
    if cfg.removal.schedule_force:
        reward_target = depth_schedule.scheduled_force_n(state.removal.force_target_n, step, xp)
    terms = reward_terms(normal_force, reward_target, terminated.astype(obs.dtype), steps_left,
                         state.action_change, cfg, xp, removal_terms)
    reward = total_reward(terms, cfg)
    done = terminated | (step >= cfg.episode_steps)
    normal_force = xp.where(finite, normal_force, 0.0)
    metrics = {
        "normal_force_n": normal_force,
        "force_error_n": xp.where(finite, normal_force - target, 0.0),
        "in_contact": (normal_force > 0.05 * target).astype(obs.dtype),
    }
    if state.removal is not None:
        metrics.update({key: getattr(state.removal, key) for key in removal_model.TRACE_KEYS})
    if state.landed is not None:  # the guarded approach ends at the first press
        state = state._replace(landed=state.landed | (
            normal_force >= APPROACH_CONTACT_FRACTION * target))
    return state._replace(step=step), obs, reward, terminated, done, terms, metrics
