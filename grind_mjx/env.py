"""The batched MJX grinding environment (brax `Env` interface) and its training wrapper.

One environment is one episode of the cell; `brax.envs.wrappers.training.VmapWrapper` batches
it. Per-episode physics (stiffness, mount damping, friction) are leaves of the `mjx.Model` that
`_episode_model` replaces inside the step, so every environment of a batch has its own values
without recompiling. The control semantics are `grind_mjx.control`, shared with the twin.
"""

from __future__ import annotations

import threading
from typing import Dict

import jax
import jax.numpy as jnp
import numpy as np

from grind_mjx import import_mjx

mjx = import_mjx()  # before brax, which imports MJX too

from brax.envs.base import Env, State, Wrapper  # noqa: E402
from brax.envs.wrappers import training as brax_training  # noqa: E402

from grind_mjx import control  # noqa: E402
from grind_mjx.batching import over_local_devices_batched, as_device_values  # noqa: E402
from grind_mjx.cell import Cell  # noqa: E402
from grind_mjx.control import EpisodeParams  # noqa: E402
from grind_mjx.config import REWARD_TERMS  # noqa: E402

METRIC_KEYS = ("normal_force_n", "force_error_n", "abs_force_error_n", "in_contact")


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
        # wraps them) instead of tracing MJX again; one trace of a period took 10-21 s of
        # Python on 2 cores. The lock makes a second thread wait for the first trace rather
        # than make its own (the first evaluation traces beside the training program).
        self._period = jax.jit(self._period_impl)
        self._start = jax.jit(self._start_impl)
        self._trace_lock = threading.RLock()

    # -- brax Env interface -----------------------------------------------------------------

    @property
    def observation_size(self) -> int:
        return self.cfg.observation_size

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
        return self.reset_with_params(params, key_noise)

    def reset_with_params(self, params: EpisodeParams, rng: jax.Array) -> State:
        """Starts an episode with given parameters; `rng` drives the sensor noise."""
        params = control.as_params(params, jnp, jnp.float32)
        with self._trace_lock:
            return self._start(params, rng)

    def _start_impl(self, params: EpisodeParams, rng: jax.Array) -> State:
        ids, consts = self._ids, self._consts
        cstate = control.initial_control_state(params, consts, self.cfg, jnp)
        q_arm, q_mount = control.initial_posture(consts, cstate, jnp)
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
        all_metrics = {"reward": zero, **{f"reward/{k}": zero for k in REWARD_TERMS}}
        all_metrics.update({k: zero for k in METRIC_KEYS})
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
            self._consts, cstate, d0.qpos[ids.workpiece_qpos], cfg, jnp)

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
        cstate = cstate._replace(plate_point=plate_pos[-1], plate_normal=normal)
        sensor_mean = sensor_sum / cfg.substeps
        rng, key_noise = jax.random.split(rng)
        finite = control.physics_finite(d.qpos, d.qvel, jnp)
        force, torque = ids.force_torque(sensor_mean)
        cstate, obs, reward, terminated, _, terms, metrics = control.finish_step(
            self._consts, cstate, cfg, force, torque, d.site_xmat[ids.ft_site], normal,
            jax.random.normal(key_noise, (6,)), finite, jnp)
        metrics = {**metrics, "abs_force_error_n": jnp.abs(metrics["force_error_n"])}
        # A diverged state never leaves the step: keep the last finite one (the episode ends).
        d = jax.tree_util.tree_map(lambda new, old: jnp.where(finite, new, old), d, d0)
        sensor_mean = jnp.where(finite, sensor_mean, d0.sensordata)
        all_metrics = {"reward": reward, **{f"reward/{k}": v for k, v in terms.items()}}
        all_metrics.update({k: metrics[k] for k in METRIC_KEYS})
        return (d, obs, reward, terminated.astype(jnp.float32), all_metrics, cstate, rng,
                self._wrench(d, sensor_mean))

    # -- pieces -----------------------------------------------------------------------------

    def _episode_model(self, params: EpisodeParams) -> mjx.Model:
        """The MJX model with this episode's stiffness (N/m), mount damping and friction."""
        ids, m = self._ids, self._mx
        k = params.stiffness_n_per_m
        return m.replace(
            jnt_stiffness=m.jnt_stiffness.at[ids.workpiece_joint].set(k),
            dof_damping=m.dof_damping.at[ids.workpiece_dof].set(
                control.mount_damping(k, self._consts.mount_mass_kg, self.cfg, jnp)),
            pair_friction=m.pair_friction.at[ids.contact_pair, :2].set(params.friction),
        )

    def _command_kinematics(self, m: mjx.Model, d: mjx.Data, q_cmd: jax.Array):
        """TCP position (3,), rotation (3, 3) and Jacobian (6, 7) at the commanded posture."""
        ids = self._ids
        dk = d.replace(qpos=d.qpos.at[ids.arm_qpos].set(q_cmd))
        dk = mjx.com_pos(m, mjx.kinematics(m, dk))
        pos = dk.site_xpos[ids.tcp_site]
        jacp, jacr = mjx.jac(m, dk, pos, self._tcp_body)
        jac = jnp.concatenate([jacp.T, jacr.T])[:, ids.arm_dof]
        return pos, dk.site_xmat[ids.tcp_site], jac

    def _wrench(self, d: mjx.Data, sensordata: jax.Array) -> jax.Array:
        ids, c = self._ids, self._consts
        f, t = control.compensate_gravity(*ids.force_torque(sensordata), d.site_xmat[ids.ft_site],
                                          c.tool_mass_kg, c.tool_com_site_m, jnp)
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


# ---------------------------------------------------------------------------------------------
# TRAINING WRAPPERS


class FreshResetWrapper(Wrapper):
    """Auto-reset that draws a new episode on every reset.

    brax's `AutoResetWrapper` restores a cached first state, so every episode of an environment
    would replay one randomised sample. This wrapper calls the environment's `reset` with a new
    key whenever an episode ends, and keeps the episode bookkeeping of `EpisodeWrapper`.
    """

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state.info["reset_rng"] = rng
        return state

    def step(self, state: State, action: jax.Array) -> State:
        if "steps" in state.info:
            state.info["steps"] = jnp.where(state.done, 0, state.info["steps"])
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        keys = jax.vmap(jax.random.split)(state.info["reset_rng"])
        kept = ("control", "rng", "wrench")

        def pick(new, old):
            done = jnp.reshape(state.done, state.done.shape + (1,) * (old.ndim - state.done.ndim))
            return jnp.where(done > 0, new, old)

        current = (state.pipeline_state, {k: state.info[k] for k in kept}, state.obs)

        def with_fresh_episodes(_):
            fresh = self.env.reset(keys[:, 1])
            return jax.tree_util.tree_map(
                pick, (fresh.pipeline_state, {k: fresh.info[k] for k in kept}, fresh.obs), current)

        # The reset (a new part's path, posture and relief for every environment) is computed
        # only in the steps where some episode of the batch ended: most steps none does.
        pipeline_state, fresh_info, obs = jax.lax.cond(
            jnp.any(state.done > 0), with_fresh_episodes, lambda _: current, None)
        info = {**state.info, **fresh_info}
        info["reset_rng"] = keys[:, 0]
        return state.replace(pipeline_state=pipeline_state, obs=obs,
                             info=info)


class PrivilegedCriticWrapper(Wrapper):
    """The observation as brax's asymmetric actor-critic reads it: a dict of "state" (the
    policy's observation, unchanged) and "privileged_state" (it, then
    `control.privileged_state`: stiffness, delay and the true force, for the critic alone).

    Wraps one `GrindEnv` (inside the batching). brax's PPO networks pick "state" for the
    policy and "privileged_state" for the value (`training.network_factory`).
    """

    @property
    def observation_size(self) -> Dict[str, int]:
        size = self.env.observation_size
        return {"state": size, "privileged_state": size + len(control.PRIVILEGED_LAYOUT)}

    def reset(self, rng: jax.Array) -> State:
        return self._with_privileged(self.env.reset(rng))

    def step(self, state: State, action: jax.Array) -> State:
        return self._with_privileged(self.env.step(state.replace(obs=state.obs["state"]), action))

    def _with_privileged(self, state: State) -> State:
        extra = control.privileged_state(state.info["control"], state.info["wrench"],
                                         state.metrics["force_error_n"], self.env.cfg, jnp)
        return state.replace(obs={"state": state.obs,
                                  "privileged_state": jnp.concatenate([state.obs, extra])})


def wrap_for_training(env: Env, episode_length: int, action_repeat: int = 1,
                      randomization_fn=None, privileged_critic: bool = False) -> Wrapper:
    """brax's training wrapping (batching, episode length) with `FreshResetWrapper` as the reset.

    `env` is a `GrindEnv` (vmapped here); the signature is brax's `wrap_env_fn`, plus
    `privileged_critic` (`PrivilegedCriticWrapper`, `ppo.privileged_critic`).
    """
    if randomization_fn is not None:
        raise ValueError("randomization_fn is not used: GrindEnv randomises in its own reset")
    if privileged_critic:
        env = PrivilegedCriticWrapper(env)
    env = brax_training.VmapWrapper(env)
    env = brax_training.EpisodeWrapper(env, episode_length, action_repeat)
    return FreshResetWrapper(env)


# ---------------------------------------------------------------------------------------------
# ROLLOUTS OF A GIVEN dz SEQUENCE


def _trace_row(env: GrindEnv, state: State, nxt: State) -> Dict[str, jax.Array]:
    """What a rollout records of one control step (`state` before it, `nxt` after)."""
    row = {k: nxt.metrics[k] for k in ("normal_force_n", "force_error_n", "in_contact")}
    row.update(reward=nxt.reward, done=nxt.done, wrench=nxt.info["wrench"], obs=state.obs,
               tcp_pos_m=nxt.pipeline_state.site_xpos[env.cell.ids.tcp_site])
    return row


def make_rollout(env: GrindEnv):
    """A jitted `rollout(params, actions, key) -> trace` for one episode, vmappable.

    Args (of the returned function):
      params: `EpisodeParams` of scalars; actions: (T,) actions in [-1, 1]; key: PRNG key.
    Returns:
      dict of (T,) arrays "normal_force_n", "force_error_n", "in_contact", "reward", "done",
      and "wrench" (T, 6), "tcp_pos_m" (T, 3) and "obs" (T, obs) (the observation each action
      was chosen on). The episode is not reset after a termination: read "done".
    """

    def rollout(params: EpisodeParams, actions: jax.Array, key: jax.Array) -> Dict[str, jax.Array]:
        state = env.reset_with_params(params, key)

        def one(state, action):
            nxt = env.step(state, action[None])
            return nxt, _trace_row(env, state, nxt)

        _, trace = jax.lax.scan(one, state, actions)
        return trace

    return jax.jit(rollout)


def make_closed_loop_rollout(env: GrindEnv, act, steps: int | None = None):
    """A jitted batch rollout of a controller: `run(params, keys, choice, shared) -> trace`.

    Args:
      act: `act(obs (obs,), memory (MEMORY_SIZE,), choice, shared) -> (action (1,), memory)`,
        pure; `choice` is per episode (e.g. which controller), `shared` is common to all
        episodes (e.g. policy parameters).
      steps: control steps per episode (default: the config's episode length).
    Each episode's memory starts as `controllers.initial_memory` with the tuned schedule.
    The returned function takes `EpisodeParams` of (E,) arrays, (E, 2) keys, (E,) choices and
    the shared pytree, and returns (E, T) traces as `make_rollout`, plus "action". The batch
    is spread over this process's devices (`grind_mjx.batching`): on a CPU split into two
    devices a validation batch of 32 episodes ran 1.6x faster than on one.
    """
    from grind_mjx import controllers

    steps = steps or env.cfg.episode_steps
    act_batch = jax.vmap(act, in_axes=(0, 0, 0, None))
    row_batch = jax.vmap(lambda state, nxt: _trace_row(env, state, nxt))

    def episodes(params, keys, choice, shared):
        # vmap inside the scan, as brax's training unroll has it: the environment's jitted
        # period is then called with the same kind of values as in training and reuses its
        # trace (GrindEnv.__init__).
        state = as_device_values(jax.vmap(env.reset_with_params)(params, keys))

        def one(carry, _):
            state, memory = carry
            action, memory = act_batch(state.obs, memory, choice, shared)
            nxt = jax.vmap(env.step)(state, action)
            return (nxt, memory), {**row_batch(state, nxt), "action": action[:, 0]}

        memory = jax.vmap(lambda k: controllers.initial_memory(
            k, controllers.TUNED_SCHEDULE, jnp))(params.stiffness_n_per_m)
        _, trace = jax.lax.scan(one, (state, memory), None, length=steps)
        return jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), trace)  # (T, E) -> (E, T)

    return over_local_devices_batched(episodes, in_axes=(0, 0, 0, None))
