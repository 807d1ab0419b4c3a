"""The MJX grinding environment (brax's `Env` interface): one episode of the cell.

`grind_mjx.mjx.wrappers.wrap_for_training` batches it for brax's PPO. Per-episode physics
(stiffness, mount damping, friction) are leaves of the `mjx.Model` that `_episode_model`
replaces inside the step, so every environment of a batch has its own values without
recompiling. The control semantics are `grind_mjx.control`, shared with the twin.
"""

from __future__ import annotations

import threading

import jax
import jax.numpy as jnp
import numpy as np

from brax.envs.base import Env, State
from mujoco import mjx

from grind_mjx import control
from grind_mjx.control import removal as removal_model
from grind_mjx.control.state import EpisodeParams
from grind_mjx.twin.cell import Cell

class _JaxWithSlices:
    """jax.numpy with lax's `dynamic_slice` and `dynamic_update_slice`: the step's `xp`, with
    which the control code reads and writes a removal window as one block of the grid
    (`grind_mjx.control.removal_grid`); the control code imports no JAX itself."""

    dynamic_slice = staticmethod(jax.lax.dynamic_slice)
    dynamic_update_slice = staticmethod(jax.lax.dynamic_update_slice)

    def __getattr__(self, name):
        return getattr(jnp, name)


JAX_WITH_SLICES = _JaxWithSlices()

METRIC_KEYS = ("normal_force_n", "force_error_n", "abs_force_error_n", "in_contact")
REMOVAL_METRIC_KEYS = removal_model.TRACE_KEYS
"""The per-step metrics removal adds (`control.finish_step`)."""


class GrindEnv(Env):
    """The grinding task on one workpiece, stepped by MJX (impl "jax").

    Observation: (6,), (8,) or (7 H,) per `CellConfig.observation_mode`; action: (1,) in
    [-1, 1], the normal compensation over dz_max. `state.info["wrench"]` is the compensated,
    noise-free wrench (6,) (N, N m); `state.metrics` holds each reward term as "reward/<name>"
    and the per-step metrics of `METRIC_KEYS`.
    """

    def __init__(self, cell: Cell):
        self.cell = cell
        self.cfg = cell.cfg
        # This process's own first device: in a multi-process run MJX's default would be
        # process 0's, which the others cannot address.
        self._device = jax.local_devices()[0]
        self._mx = mjx.put_model(cell.model, device=self._device, impl="jax")
        self._consts = jax.tree_util.tree_map(lambda c: jnp.asarray(np.asarray(c, np.float32)),
                                              cell.consts)
        self._ids = cell.ids
        self._tcp_body = int(cell.model.site_bodyid[cell.ids.tcp_site])
        self._template = _template_data(cell, self._mx, self._device)
        # The control period and the reset as jitted functions of their own leaves: each
        # program that steps this environment (training, the evaluation rollout, the summary)
        # then reuses one trace of them (traced per environment, whatever vmap, scan or pmap
        # wraps them) instead of tracing MJX again, which takes many seconds of Python on a
        # CPU. The lock makes a second thread wait for the first trace rather
        # than make its own (the first evaluation traces beside the training program).
        self._period = jax.jit(self._period_impl)
        self._start = jax.jit(self._start_impl)
        self._trace_lock = threading.RLock()

    # -- brax Env interface -----------------------------------------------------------------

    @property
    def observation_size(self) -> int:
        return self.cfg.observation_size

    @property
    def metric_keys(self):
        """The per-step metrics in `state.metrics`: `METRIC_KEYS`, and with removal on
        `REMOVAL_METRIC_KEYS`."""
        return METRIC_KEYS + (REMOVAL_METRIC_KEYS if self.cfg.removal.enabled else ())

    @property
    def action_size(self) -> int:
        return 1

    @property
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array) -> State:
        """Starts an episode with freshly drawn parameters (see `control.episode_from_uniforms`)."""
        key_params, key_noise = jax.random.split(rng)
        u = jax.random.uniform(key_params, (control.NUM_UNIFORMS,))
        params = control.episode_from_uniforms(u, self.cfg, self._consts, jnp)
        # The sensor's delay and drift from a key of their own (control.NUM_SENSOR_UNIFORMS).
        u_sensor = jax.random.uniform(jax.random.fold_in(key_params, 1),
                                      (control.NUM_SENSOR_UNIFORMS,))
        params = control.sensor_from_uniforms(params, u_sensor, self.cfg, jnp)
        if self.cfg.robot.randomised:  # the arm from a key of its own (NUM_ARM_UNIFORMS)
            u_arm = jax.random.uniform(jax.random.fold_in(key_params, 2),
                                       (control.NUM_ARM_UNIFORMS,))
            params = control.arm_from_uniforms(params, u_arm, self.cfg, jnp)
        if self.cfg.tool_estimate_randomised or self.cfg.fixture_randomised:
            u_cell = jax.random.uniform(jax.random.fold_in(key_params, 3),
                                        (control.NUM_TOOL_FIXTURE_UNIFORMS,))
            params = control.tool_and_fixture_from_uniforms(params, u_cell, self.cfg, jnp)
        return self.reset_with_params(params, key_noise)

    def reset_with_params(self, params: EpisodeParams, rng: jax.Array) -> State:
        """Starts an episode with given parameters; `rng` drives the sensor noise."""
        params = control.as_params(params, jnp, jnp.float32)
        with self._trace_lock:
            return self._start(params, rng)

    def _start_impl(self, params: EpisodeParams, rng: jax.Array) -> State:
        ids, consts = self._ids, self._consts
        cstate = control.initial_control_state(params, consts, self.cfg, jnp)
        q_arm, q_mount = control.initial_posture(consts, cstate, self.cfg, jnp)
        # Start from a template Data instead of running mjx.forward here: this reset runs in
        # every step of training (for the environments whose episode ended), and mjx.step
        # recomputes everything derived from qpos, qvel and ctrl before it integrates (the
        # plate's pose is a model field, set before every physics step).
        d = self._template
        qpos = d.qpos.at[ids.arm_qpos].set(q_arm).at[ids.workpiece_qpos].set(q_mount)
        ctrl = d.ctrl.at[ids.arm_act].set(q_arm)
        d = d.replace(qpos=qpos, qvel=jnp.zeros_like(d.qvel), ctrl=ctrl)
        rng, key_noise = jax.random.split(rng)
        zero3 = jnp.zeros(3)
        obs, cstate = control.sensed_observation(zero3, zero3, cstate,
                                                 jax.random.normal(key_noise, (6,)), self.cfg, jnp)
        zero = jnp.zeros(())
        info = {"control": cstate, "rng": rng, "wrench": jnp.zeros(6)}
        all_metrics = {"reward": zero,
                       **{f"reward/{k}": zero for k in self.cfg.reward_term_names}}
        all_metrics.update({k: zero for k in self.metric_keys})
        return State(d, obs, zero, zero, all_metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        """One control period: dz, IK, `substeps` physics steps with interpolated joint targets."""
        with self._trace_lock:
            d, obs, reward, done, metrics, cstate, rng, wrench = self._period(
                state.pipeline_state, state.info["control"], state.info["rng"], action)
        info = {**state.info, "control": cstate, "rng": rng, "wrench": wrench}
        return state.replace(pipeline_state=d, obs=obs, reward=reward, done=done,
                             metrics=metrics, info=info)

    def _period_impl(self, d0: mjx.Data, cstate, rng: jax.Array, action: jax.Array):
        """`step` on the leaves it reads: (Data, ControlState, key, action (1,)) -> the new
        Data, obs, reward, done, metrics, ControlState, key and wrench (6,)."""
        ids, cfg = self._ids, self.cfg
        cstate = control.apply_action(cstate, action[0], cfg, jnp)
        m = self._episode_model(cstate.params)
        q_prev = d0.ctrl[ids.arm_act]
        tcp_pos, tcp_rot, jac = self._command_kinematics(m, d0, q_prev)
        q_next = control.joint_command(self._consts, cstate, cfg, tcp_pos, tcp_rot, jac, q_prev,
                                       jnp)

        substeps = jnp.arange(cfg.substeps)
        plate_pos, plate_quat, normals = control.plate_frames(
            self._consts, cstate, d0.qpos[ids.workpiece_qpos], cfg, JAX_WITH_SLICES)

        def physics_step(carry, xs):
            d, sensor_sum = carry
            substep, pos, quat = xs
            ctrl = d.ctrl.at[ids.arm_act].set(
                control.interpolate_command(q_prev, q_next, substep, cfg))
            m_plate = m.replace(body_pos=m.body_pos.at[ids.plate_body].set(pos),
                                body_quat=m.body_quat.at[ids.plate_body].set(quat))
            d = mjx.step(m_plate, d.replace(ctrl=ctrl))
            return (d, sensor_sum + d.sensordata), None

        (d, sensor_sum), _ = jax.lax.scan(
            physics_step, (d0, jnp.zeros_like(d0.sensordata)), (substeps, plate_pos, plate_quat))
        normal = normals[-1]
        start = (cstate.plate_point, cstate.plate_normal)
        cstate = cstate._replace(plate_point=plate_pos[-1], plate_normal=normal)
        sensor_mean = sensor_sum / cfg.substeps
        rng, key_noise = jax.random.split(rng)
        finite = control.physics_finite(d.qpos, d.qvel, jnp)
        force, torque = ids.force_torque(sensor_mean)
        cstate, obs, reward, terminated, _, terms, metrics = control.finish_step(
            self._consts, cstate, cfg, force, torque, d.site_xmat[ids.ft_site], normal,
            jax.random.normal(key_noise, (6,)), finite, JAX_WITH_SLICES, start)
        metrics = {**metrics, "abs_force_error_n": jnp.abs(metrics["force_error_n"])}
        # A diverged state never leaves the step: keep the last finite one (the episode ends).
        d = jax.tree_util.tree_map(lambda new, old: jnp.where(finite, new, old), d, d0)
        sensor_mean = jnp.where(finite, sensor_mean, d0.sensordata)
        all_metrics = {"reward": reward, **{f"reward/{k}": v for k, v in terms.items()}}
        all_metrics.update({k: metrics[k] for k in self.metric_keys})
        return (d, obs, reward, terminated.astype(jnp.float32), all_metrics, cstate, rng,
                self._wrench(d, sensor_mean, cstate.params))

    # -- pieces -----------------------------------------------------------------------------

    def _episode_model(self, params: EpisodeParams) -> mjx.Model:
        """The MJX model with this episode's stiffness (N/m), mount damping and friction, and
        with arm randomisation its arm's servo gains and joint damping."""
        ids, m, c = self._ids, self._mx, self._consts
        k = params.stiffness_n_per_m
        dof_damping = m.dof_damping.at[ids.workpiece_dof].set(
            control.mount_damping(k, c.mount_mass_kg, self.cfg, jnp))
        fields = {}
        if self.cfg.robot.randomised:
            kp, kv, damping = control.arm_fields(params, c.arm_kp, c.arm_kv, c.arm_damping, jnp)
            dof_damping = dof_damping.at[ids.arm_dof].set(damping)
            fields = dict(
                actuator_gainprm=m.actuator_gainprm.at[ids.arm_act, 0].set(kp),
                actuator_biasprm=m.actuator_biasprm.at[ids.arm_act, 1].set(-kp)
                .at[ids.arm_act, 2].set(-kv))
        return m.replace(
            jnt_stiffness=m.jnt_stiffness.at[ids.workpiece_joint].set(k),
            dof_damping=dof_damping,
            pair_friction=m.pair_friction.at[ids.contact_pair, :2].set(params.friction),
            **fields)

    def _command_kinematics(self, m: mjx.Model, d: mjx.Data, q_cmd: jax.Array):
        """TCP position (3,), rotation (3, 3) and Jacobian (6, n) at the commanded posture."""
        ids = self._ids
        dk = d.replace(qpos=d.qpos.at[ids.arm_qpos].set(q_cmd))
        dk = mjx.com_pos(m, mjx.kinematics(m, dk))
        pos = dk.site_xpos[ids.tcp_site]
        jacp, jacr = mjx.jac(m, dk, pos, self._tcp_body)
        jac = jnp.concatenate([jacp.T, jacr.T])[:, ids.arm_dof]
        return pos, dk.site_xmat[ids.tcp_site], jac

    def _wrench(self, d: mjx.Data, sensordata: jax.Array, params: EpisodeParams) -> jax.Array:
        """The period's noise-free wrench (6,), compensated with the episode's estimate of
        the tool (`control.tool_estimate`)."""
        ids = self._ids
        f, t = control.compensate_gravity(*ids.force_torque(sensordata), d.site_xmat[ids.ft_site],
                                          *control.tool_estimate(self._consts, params), jnp)
        return jnp.nan_to_num(jnp.concatenate([f, t]))


def _template_data(cell: Cell, mx: mjx.Model, device) -> mjx.Data:
    """An MJX Data of the cell at its home posture with the spindle commanded, made once.

    Only qpos, qvel and ctrl matter: `mjx.step` derives the rest before it integrates.
    """
    ids = cell.ids
    d = mjx.make_data(mx, device=device)
    q_home = jnp.asarray(cell.consts.q_start[0], jnp.float32)
    return d.replace(qpos=d.qpos.at[ids.arm_qpos].set(q_home),
                     ctrl=d.ctrl.at[ids.arm_act].set(q_home).at[ids.spindle_act].set(
                         cell.cfg.spindle_speed_rad_per_s))
