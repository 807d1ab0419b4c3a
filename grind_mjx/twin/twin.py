"""The plain-MuJoCo twin: the same cell and control semantics stepped by the C engine.

IK runs in numpy on `mujoco.mj_jacSite`. No JAX, so exported policies can be checked, and
deployed, without it.
"""

from __future__ import annotations

from typing import Callable, Dict, Optional

import mujoco
import numpy as np

from grind_mjx import control
from grind_mjx.control import ControlState, EpisodeParams, removal
from grind_mjx.task import surfaces
from grind_mjx.task.scalar_surface import ScalarSurface
from grind_mjx.twin.cell import Cell


class Twin:
    """One environment of the cell in C MuJoCo.

    Usage: `obs = twin.reset(params)`, then `obs, reward, done, info = twin.step(action)`.
    """

    def __init__(self, cell: Cell, seed: int = 0, scalar_surface: bool = True):
        """`scalar_surface`: sample the part with `ScalarSurface` (the same contact to
        rounding, several times faster) rather than the batched `surfaces` code."""
        self.cell = cell
        self._scalar_surface = scalar_surface
        self._surface: Optional[ScalarSurface] = None
        self.cfg = cell.cfg
        self.model = _copy_model(cell.model)
        self.data = mujoco.MjData(self.model)
        self._kin = mujoco.MjData(self.model)  # scratch data for the IK's forward kinematics
        self._rng = np.random.default_rng(seed)
        self._jac = np.zeros((6, self.model.nv))  # position rows, then rotation rows
        self.state: Optional[ControlState] = None
        self.noise = np.zeros(6)  # the sensor noise's unit draws of the last reading (6,)
        # The array module the control semantics run with: numpy, whose tiny-array fast paths
        # (`grind_mjx.task.arrays`) give the general code's bits; `arrays.GeneralNumpy()`
        # runs the general code instead (a test holds the traces equal).
        self.xp = np
        act = cell.ids.arm_act
        # the arm's controls as a slice where they are contiguous: cheaper to write than an
        # index array ten times a period
        contiguous = np.array_equal(act, np.arange(act[0], act[0] + len(act)))
        self._arm_ctrl = slice(int(act[0]), int(act[-1]) + 1) if contiguous else act

    # -- episode --------------------------------------------------------------------------

    def sample_params(self) -> EpisodeParams:
        """Draws one episode's parameters from the config's distributions."""
        params = control.episode_from_uniforms(self._rng.random(control.NUM_UNIFORMS),
                                               self.cfg, self.cell.consts, np)
        params = control.sensor_from_uniforms(
            params, self._rng.random(control.NUM_SENSOR_UNIFORMS), self.cfg, np)
        if self.cfg.robot.randomised:
            params = control.arm_from_uniforms(
                params, self._rng.random(control.NUM_ARM_UNIFORMS), self.cfg, np)
        if self.cfg.tool_estimate_randomised or self.cfg.fixture_randomised:
            params = control.tool_and_fixture_from_uniforms(
                params, self._rng.random(control.NUM_TOOL_FIXTURE_UNIFORMS), self.cfg, np)
        return params

    def reset(self, params: Optional[EpisodeParams] = None,
              removal_depth_m: Optional[np.ndarray] = None) -> np.ndarray:
        """Starts an episode with `params` (drawn if None); returns the first observation.
        `removal_depth_m` (Gy, Gx): with removal on, start on a part already ground to this
        depth grid (an earlier pass's, `removal_fields`), whose removed volume it counts on
        from; None: a fresh part."""
        params = params if params is not None else self.sample_params()
        params = control.as_params(params, np, np.float64)
        xp = self.xp
        m, d, ids, consts = self.model, self.data, self.cell.ids, self.cell.consts
        k = float(params.stiffness_n_per_m)
        m.jnt_stiffness[ids.workpiece_joint] = k
        m.dof_damping[ids.workpiece_dof] = control.mount_damping(
            k, self.cell.consts.mount_mass_kg, self.cfg, xp)
        m.pair_friction[ids.contact_pair, :2] = float(params.friction)  # both sliding directions
        if self.cfg.robot.randomised:
            write_arm_fields(self.cell, params, m.actuator_gainprm, m.actuator_biasprm,
                             m.dof_damping)
        mujoco.mj_resetData(m, d)
        self.state = control.initial_control_state(params, consts, self.cfg, xp)
        if removal_depth_m is not None and self.state.removal is not None:
            self.state = self.state._replace(removal=removal.carried_over(
                self.state.removal, removal_depth_m, self.cfg, xp))
        if self._scalar_surface:
            self._surface = ScalarSurface(consts.bank, params.part, params.relief)
        q_arm, q_mount = control.initial_posture(consts, self.state, self.cfg, xp)
        d.qpos[ids.arm_qpos] = q_arm
        d.qpos[ids.workpiece_qpos] = q_mount
        d.ctrl[ids.arm_act] = q_arm
        d.ctrl[ids.spindle_act] = self.cfg.spindle_speed_rad_per_s
        m.body_pos[ids.plate_body] = self.state.plate_point
        m.body_quat[ids.plate_body] = surfaces.plate_quaternion(self.state.plate_normal, xp)
        mujoco.mj_forward(m, d)
        self._sensor_mean = d.sensordata.copy()
        zero = np.zeros(3)
        self.noise = self._rng.standard_normal(6)
        obs, self.state = control.sensed_observation(zero, zero, self.state, self.noise,
                                                     self.cfg, xp)
        return obs

    def step(self, action: float):
        """One control period. Returns (obs, reward, done, info) with info holding the
        reward terms, the per-step metrics, the noise-free compensated wrench "wrench" and
        the sensor's reading before compensation, "wrench_raw" (6,) (N, N m)."""
        state = control.apply_action(self.state, np.asarray(action, dtype=np.float64), self.cfg,
                                     self.xp)
        target, rot_des = control.tcp_command(self.cell.consts, state, self.cfg, self.xp,
                                              self._surface)
        return self._period(state, target, rot_des)

    def step_to_pose(self, target_m: np.ndarray, rot_des: np.ndarray, head_centre_m: np.ndarray):
        """One control period toward a commanded TCP pose, `target_m` (3,) and `rot_des`
        (3, 3), world, as a robot is commanded (`grind_mjx.deploy.TwinRobot`), the contact
        placed under `head_centre_m` (3,), the commanded head's centre over the undeformed
        part; the episode's own press and path are not used. Returns `step`'s tuple."""
        return self._period(self.state, target_m, rot_des, (head_centre_m, rot_des[:, 2]))

    def _period(self, state: ControlState, target_m, rot_des, commanded=None):
        """The physics and sensing of one control period toward the pose (`target_m`,
        `rot_des`); `commanded`: `control.plate_at`'s."""
        m, d, ids, consts, xp = self.model, self.data, self.cell.ids, self.cell.consts, self.xp
        q_prev = d.ctrl[ids.arm_act].copy()
        tcp_pos, tcp_rot, jac = self._command_kinematics(q_prev)
        q_next = control.pose_ik(consts, state.params.part, target_m, rot_des, self.cfg, tcp_pos,
                                 tcp_rot, jac, q_prev, xp)
        plate_pos, plate_quat, normals = control.plate_frames(
            consts, state, d.qpos[ids.workpiece_qpos], self.cfg, xp, self._surface, commanded)
        n = self.cfg.substeps
        commands = control.interpolate_command(q_prev, q_next, np.arange(n)[:, None], self.cfg)
        # the arrays' views fetched once: each attribute access of MuJoCo's makes a new one
        ctrl, sensordata, arm = d.ctrl, d.sensordata, self._arm_ctrl
        body_pos, body_quat = m.body_pos[ids.plate_body], m.body_quat[ids.plate_body]
        sensor_sum = np.zeros_like(sensordata)
        for i in range(n):
            ctrl[arm] = commands[i]
            body_pos[:] = plate_pos[i]
            body_quat[:] = plate_quat[i]
            mujoco.mj_step(m, d)
            np.add(sensor_sum, sensordata, out=sensor_sum)
        self._sensor_mean = sensor_sum / n
        raw = ids.force_torque(self._sensor_mean)
        start = (state.plate_point, state.plate_normal)
        state = state._replace(plate_point=plate_pos[-1], plate_normal=normals[-1])
        (self.state, obs, reward, _, done, terms, metrics), wrench = self._sense(
            state, raw, normals[-1], start)
        return obs, float(reward), bool(done), {
            "terms": terms, "metrics": metrics, "wrench": wrench,
            "wrench_raw": np.concatenate(raw)}

    def _command_kinematics(self, q_cmd: np.ndarray):
        """TCP position (3,), rotation (3, 3) and Jacobian (6, n) at the commanded posture."""
        m, k, ids = self.model, self._kin, self.cell.ids
        k.qpos[ids.arm_qpos] = q_cmd
        mujoco.mj_kinematics(m, k)
        mujoco.mj_comPos(m, k)
        mujoco.mj_jacSite(m, k, self._jac[:3], self._jac[3:], ids.tcp_site)
        jac = self._jac[:, ids.arm_dof]
        return k.site_xpos[ids.tcp_site].copy(), k.site_xmat[ids.tcp_site].reshape(3, 3).copy(), jac

    def _sense(self, state: ControlState, raw, normal: np.ndarray, period_start):
        """(`control.finish_step`'s outputs, and the period's gravity-compensated, noise-free
        wrench (6,) (N, N m) in the sensor frame, compensated with the episode's estimate of
        the tool), from the period's mean reading `raw` (force (3,), torque (3,))."""
        d, ids, consts, xp = self.data, self.cell.ids, self.cell.consts, self.xp
        site_rot = d.site_xmat[ids.ft_site].reshape(3, 3)
        compensated = control.compensate_gravity(*raw, site_rot,
                                                 *control.tool_estimate(consts, state.params), xp)
        self.noise = self._rng.standard_normal(6)
        outputs = control.finish_step(
            consts, state, self.cfg, *raw, site_rot, normal, self.noise,
            bool(control.physics_finite(d.qpos, d.qvel, xp)), xp, period_start, compensated)
        return outputs, np.concatenate(compensated)

    # -- rollouts -------------------------------------------------------------------------

    def rollout(self, params: EpisodeParams,
                controller: Callable[[np.ndarray], float] | np.ndarray,
                removal_depth_m: Optional[np.ndarray] = None) -> Dict[str, np.ndarray]:
        """Runs one episode; `controller` is a dz-action sequence (T,) or obs -> action;
        `removal_depth_m`: the depth grid it starts on (`reset`).

        Returns a trace of arrays over the steps taken: "wrench" (T, 6) compensated
        noise-free, "wrench_raw" (T, 6) the sensor's reading before compensation, "tcp_pos_m"
        (T, 3) and "tcp_rot" (T, 3, 3) the TCP's pose (world), "tool_normal_angle_deg" (T,)
        (`control.tool_normal_angle_deg`), "normal_force_n", "force_error_n", "in_contact",
        "reward", "action", "obs" (T, obs); with removal on, also "cutting_speed_m_per_s",
        "trailing_depth_m" and "peak_depth_m" (T,) and the episode's end state of removal
        (`removal_fields`).
        The trace stops at the end of the sequence, at the time limit, or at a termination.
        """
        obs = self.reset(params, removal_depth_m)
        trace: Dict[str, list] = {k: [] for k in ("wrench", "wrench_raw", "normal_force_n",
                                                   "force_error_n", "in_contact", "reward",
                                                   "action", "obs", "tcp_pos_m", "tcp_rot",
                                                   "tool_normal_angle_deg")}
        is_sequence = isinstance(controller, np.ndarray)
        for t in range(min(len(controller), self.cfg.episode_steps) if is_sequence
                       else self.cfg.episode_steps):
            action = float(controller[t]) if is_sequence else float(controller(obs))
            trace["obs"].append(obs)
            applied = float(control.applied_action(self.state, action, self.cfg, np))
            obs, reward, done, info = self.step(action)
            trace["action"].append(applied)
            trace["reward"].append(reward)
            trace["wrench"].append(info["wrench"])
            trace["wrench_raw"].append(info["wrench_raw"])
            trace["tcp_pos_m"].append(self.data.site_xpos[self.cell.ids.tcp_site].copy())
            tcp_rot = self.data.site_xmat[self.cell.ids.tcp_site].reshape(3, 3).copy()
            trace["tcp_rot"].append(tcp_rot)
            trace["tool_normal_angle_deg"].append(float(control.tool_normal_angle_deg(
                tcp_rot, self.state.plate_normal, np)))
            for key, value in info["metrics"].items():
                trace.setdefault(key, []).append(float(value))
            if done:
                break
        out = {k: np.asarray(v) for k, v in trace.items()}
        if self.state.removal is not None:
            out.update(removal_fields(self.cell, self.state))
        return out


def write_arm_fields(cell: Cell, params: EpisodeParams, gainprm, biasprm, dof_damping) -> None:
    """Writes the episode's arm servo gains and joint damping (`control.arm_fields`) into a
    model's arrays, in place: (nu, 10), (nu, 10), (nv,) for one episode, or with a leading
    (n,) axis and batched `params` for a `mujoco.batch` of them."""
    ids, c = cell.ids, cell.consts
    kp, kv, damping = control.arm_fields(params, c.arm_kp, c.arm_kv, c.arm_damping, np)
    gainprm[..., ids.arm_act, 0] = kp
    biasprm[..., ids.arm_act, 1] = -kp
    biasprm[..., ids.arm_act, 2] = -kv
    dof_damping[..., ids.arm_dof] = damping


def removal_fields(cell: Cell, state: ControlState) -> Dict[str, np.ndarray]:
    """An episode's removal at `state` as numpy arrays (`control.removal.end_fields`)."""
    fields = removal.end_fields(state.removal,
                                cell.consts.removal_origin_xy_m[np.asarray(state.params.part)],
                                cell.cfg, np)
    return {k: np.asarray(v) for k, v in fields.items()}


def _copy_model(m: mujoco.MjModel) -> mujoco.MjModel:
    """A private copy, so per-episode stiffness and friction never leak between twins."""
    import copy

    return copy.copy(m)
