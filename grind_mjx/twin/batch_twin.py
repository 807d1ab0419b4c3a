"""Many episodes of the twin at once: `mujoco.batch` steps the C engine on a thread pool, and the
control semantics (`grind_mjx.control`) run once per control period over the whole batch in
numpy.

The single `Twin` spends most of its time in Python, in the control and the plate's surface
sampling, not in `mj_step`; a batch pays the Python once for every episode. Each simulation of
a `mujoco.batch.Batch` is bit-identical to its own MjData, so an episode gives what the single
`Twin` gives with the same sensor noise (tests/test_batch_twin.py). No JAX.
"""

from __future__ import annotations

from typing import Callable, Dict, Sequence

import mujoco
import mujoco.batch
import numpy as np

from grind_mjx import control
from grind_mjx.control import ControlState, EpisodeParams, removal
from grind_mjx.task import surfaces
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import removal_fields, write_arm_fields

BatchController = Callable[[np.ndarray, np.ndarray], tuple]
"""`act(obs (n, obs), memory (n, m)) -> (action (n, 1), memory (n, m))`, numpy, as in
`grind_mjx.control.classical`."""


class BatchTwin:
    """`nsim` episodes of the cell in C MuJoCo, stepped together.

    Usage: `obs = bt.reset(params_list)` (n <= nsim episodes), then
    `obs, reward, done, metrics = bt.step(actions)` with actions (n,) in [-1, 1]. `done` stays
    set once an episode ended; its physics stops stepping, and its later rows mean nothing
    (`run` masks them).
    """

    def __init__(self, cell: Cell, nsim: int, seed: int = 0, nthread: int = 0):
        self.cell, self.cfg, self.nsim = cell, cell.cfg, nsim
        self._rng = np.random.default_rng(seed)
        self.sim = mujoco.batch.Batch(cell.model, nsim, nthread, persistent=True)
        # the IK's forward kinematics at the commanded posture, apart from the measured state
        self._kin = mujoco.batch.Batch(cell.model, nsim, nthread)
        ids = cell.ids
        self._tcp_body = int(cell.model.site_bodyid[ids.tcp_site])
        self._stiffness = self.sim.expand("jnt_stiffness")
        self._damping = self.sim.expand("dof_damping")
        self._friction = self.sim.expand("pair_friction")
        if self.cfg.robot.randomised:
            self._gain = self.sim.expand("actuator_gainprm")
            self._bias = self.sim.expand("actuator_biasprm")
        self._plate_pos = self.sim.expand("body_pos")
        self._plate_quat = self.sim.expand("body_quat")
        # An output field is copied out after every call once it is bound, so bind every
        # field read here now: bound first after a call, it would hold stale values.
        for batch, fields in ((self.sim, ("qpos", "qvel", "ctrl", "sensordata", "site_xmat")),
                              (self._kin, ("qpos", "site_xpos", "site_xmat"))):
            for name in fields:
                batch.bind(name)
        self.state: ControlState | None = None
        self.n = 0

    # -- episodes -------------------------------------------------------------------------

    def reset(self, params: Sequence[EpisodeParams]) -> np.ndarray:
        """Starts len(params) <= nsim episodes; returns their first observations (n, obs)."""
        n = len(params)
        if not 1 <= n <= self.nsim:
            raise ValueError(f"BatchTwin.reset: 1 to {self.nsim} episodes, got {n}")
        ids, consts, cfg, sim = self.cell.ids, self.cell.consts, self.cfg, self.sim
        self.n, self._ids = n, np.arange(n)
        p = control.stack_params(params)
        k = p.stiffness_n_per_m
        sim.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._stiffness[:n, ids.workpiece_joint] = k
        self._damping[:n, ids.workpiece_dof] = control.mount_damping(
            k, consts.mount_mass_kg, cfg, np)
        self._friction[:n, ids.contact_pair, :2] = p.friction[:, None]
        if cfg.robot.randomised:
            write_arm_fields(self.cell, p, self._gain[:n], self._bias[:n], self._damping[:n])
        self.state = control.initial_control_state(p, consts, cfg, np)
        q_arm, q_mount = control.initial_posture(consts, self.state, cfg, np)
        qpos, ctrl = sim.bind("qpos"), sim.bind("ctrl")
        qpos[:n, ids.arm_qpos] = q_arm
        qpos[:n, ids.workpiece_qpos] = q_mount
        ctrl[:n, ids.arm_act] = q_arm
        ctrl[:n, ids.spindle_act] = cfg.spindle_speed_rad_per_s
        self._set_plate(self.state.plate_point, surfaces.plate_quaternion(
            self.state.plate_normal, np))
        sim.forward(ids=self._ids)
        self.done = np.zeros(n, bool)
        zero = np.zeros((n, 3))
        obs, self.state = control.sensed_observation(zero, zero, self.state,
                                                     self._noise(), cfg, np)
        return obs

    def step(self, actions: np.ndarray):
        """One control period of every running episode. Returns (obs (n, obs), reward (n,),
        done (n,), metrics: each (n,)); done holds for every episode that has ended."""
        ids, consts, cfg, sim = self.cell.ids, self.cell.consts, self.cfg, self.sim
        n, running = self.n, np.flatnonzero(~self.done)
        actions = np.asarray(actions, np.float64).reshape(n)
        state = control.apply_action(self.state, actions, cfg, np)
        ctrl, qpos = sim.bind("ctrl"), sim.bind("qpos")
        q_prev = ctrl[:n, ids.arm_act].copy()
        tcp_pos, tcp_rot, jac = self._command_kinematics(q_prev)
        q_next = control.joint_command(consts, state, cfg, tcp_pos, tcp_rot, jac, q_prev, np)
        plate_pos, plate_quat, normals = control.plate_frames(
            consts, state, qpos[:n, ids.workpiece_qpos], cfg, np)
        sensor_sum = np.zeros((n, self.cell.model.nsensordata))
        for i in range(cfg.substeps):
            ctrl[:n, ids.arm_act] = control.interpolate_command(q_prev, q_next, i, cfg)
            self._set_plate(plate_pos[:, i], plate_quat[:, i])
            if len(running):
                sim.step(ids=running)
            sensor_sum += sim.bind("sensordata")[:n]
        sensor_mean = sensor_sum / cfg.substeps
        start = (state.plate_point, state.plate_normal)
        state = state._replace(plate_point=plate_pos[:, -1], plate_normal=normals[:, -1])
        site_rot = sim.bind("site_xmat")[:n, ids.ft_site].reshape(n, 3, 3)
        finite = control.physics_finite(qpos[:n], sim.bind("qvel")[:n], np)
        self.state, obs, reward, _, done, _, metrics = control.finish_step(
            consts, state, cfg, *ids.force_torque(sensor_mean), site_rot, normals[:, -1],
            self._noise(), finite, np, start)
        self.done = self.done | done
        return obs, reward, self.done.copy(), metrics

    def run(self, act: BatchController, params: Sequence[EpisodeParams],
            initial_memory: np.ndarray | None = None) -> Dict[str, np.ndarray]:
        """Runs episodes to their end under a batch controller, in chunks of `nsim`.

        `initial_memory` (E, m): the controller's memory at each episode's start (default
        zeros (E, 1)).
        Returns (E, T) arrays: "normal_force_n", "force_error_n", "in_contact", "reward" and
        "action", NaN after an episode's termination (as `evaluation.baselines.run_episodes`);
        with removal on also `grind_mjx.control.removal.TRACE_KEYS` (E, T) and each
        episode's removal at its end (`grind_mjx.twin.twin.removal_fields`, with a leading (E,) axis).
        """
        steps = self.cfg.episode_steps
        keys = ("normal_force_n", "force_error_n", "in_contact", "reward", "action") + (
            removal.TRACE_KEYS if self.cfg.removal.enabled else ())
        out = {k: np.full((len(params), steps), np.nan) for k in keys}
        ends = []  # per chunk, the removal of each episode where it ended
        memory0 = (np.zeros((len(params), 1)) if initial_memory is None
                   else np.asarray(initial_memory, np.float64))
        for start in range(0, len(params), self.nsim):
            chunk = params[start:start + self.nsim]
            rows = slice(start, start + len(chunk))
            obs, memory = self.reset(chunk), memory0[rows]
            was_done = np.zeros(len(chunk), bool)
            for t in range(steps):
                action, memory = act(obs, memory)
                action = np.asarray(action, np.float64).reshape(len(chunk))
                applied = control.applied_action(self.state, action, self.cfg, np)
                obs, reward, done, metrics = self.step(action)
                for k, v in (("reward", reward), ("action", applied), *metrics.items()):
                    out[k][rows, t] = np.where(was_done, np.nan, v)
                if self.state.removal is not None:
                    if t == 0:
                        end = {k: np.array(v) for k, v in
                               removal_fields(self.cell, self.state).items()}
                    # each episode's removal where it ended: copied once, not every period
                    ended = done & ~was_done if t else done
                    if ended.any():
                        for value, now in zip(end.values(),
                                              removal_fields(self.cell, self.state).values()):
                            value[ended] = now[ended]
                was_done = done
                if done.all():
                    break
            if self.state.removal is not None:
                ends.append(end)
        if ends:
            out.update({k: np.concatenate([e[k] for e in ends]) for k in ends[0]})
        return out

    # -- pieces ---------------------------------------------------------------------------

    def _noise(self) -> np.ndarray:
        return self._rng.standard_normal((self.n, 6))

    def _set_plate(self, pos: np.ndarray, quat: np.ndarray) -> None:
        plate = self.cell.ids.plate_body
        self._plate_pos[:self.n, plate] = pos
        self._plate_quat[:self.n, plate] = quat

    def _command_kinematics(self, q_cmd: np.ndarray):
        """TCP positions (n, 3), rotations (n, 3, 3) and Jacobians (n, 6, j) at the commanded
        postures (n, j), as `Twin._command_kinematics` per episode."""
        ids, kin, n = self.cell.ids, self._kin, self.n
        kin.bind("qpos")[:n, ids.arm_qpos] = q_cmd
        kin.forward(ids=self._ids, stage=mujoco.mjtStage.mjSTAGE_POS)
        pos = kin.bind("site_xpos")[:n, ids.tcp_site].copy()
        rot = kin.bind("site_xmat")[:n, ids.tcp_site].reshape(n, 3, 3).copy()
        jacp, jacr = kin.jac(self._tcp_body, pos, ids=self._ids)
        jac = np.concatenate([jacp, jacr], axis=1)[:, :, ids.arm_dof]
        return pos, rot, jac

