"""The project's C-MuJoCo twin as a robot behind the loop's protocol (`grind_mjx.deploy.robot`):
the loop's test, and a simulated cell whose parameters a calibration must find.

The twin is one episode of `grind_mjx.twin.Twin` (its part, stiffness, friction, sensor bias,
drift, noise and delay drawn or given as `EpisodeParams`), commanded TCP poses instead of
actions. Its sensor reports what training's sensor model makes of the physics' reading:
the raw wrench plus the episode's bias, drift and noise, `sensor_delay_steps` periods late
(`grind_mjx.control.sensing`). So the loop driving it meets what the policy met in training,
and gives evaluate.py's twin force trace (`tests/test_deploy.py`).

Where it is a model, not a robot:
- The guarded approach starts the twin's episode, which begins pressed by the taught press
  plus the episode's offset, at rest (`Twin.reset`); the loop's approach speed is not used.
- Its sensor is tared at the start as training's is: the first reading, and the readings a
  delay holds back before it, read the tool's weight as the episode's estimate has it
  (`tool_estimate`), plus the bias, drift and noise.
- The episode's offset is the part lying `offset_m` off its taught surface; the twin models
  it, as training does, by pressing every commanded pose that much further along the tool,
  and reports the TCP that much back (`read`), so that poses in the loop's world stay where
  they were commanded.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, List, Optional

import numpy as np

from grind_mjx import control
from grind_mjx.control import EpisodeParams
from grind_mjx.deploy import rotations
from grind_mjx.deploy.robot import Reading
from grind_mjx.task.config import MAX_SENSOR_DELAY_STEPS
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.reach import descends
from grind_mjx.twin.twin import Twin

RETRACT_SPEED_M_PER_S = 0.05
"""`move_to`'s speed, as a robot's linear move (UR's moveL) has one."""
SETTLE_PERIODS = 10
"""Control periods `move_to` holds its pose at the end, for the arm to settle."""
TURN_SPEED_RAD_PER_S = 0.5
"""`move_to`'s turning speed."""
APPROACH_CLEARANCE_M = 0.02
"""How far above the start a later guarded approach begins (m)."""


class TwinRobot:
    """One twin episode as a `Robot`.

    Args:
      cell: the twin's cell (part, config: the true stiffness range, noise, delay range).
      params: the episode (`Twin.sample_params` draws one; `streams.episode_set` names them).
      seed: the twin's noise stream (`Twin(cell, seed)`).
      tool_mass_kg: the tool's true mass below the sensor (kg), its bodies' masses scaled to
        it; None: the cell's MJCF tool (`consts.tool_mass_kg`).

    `trace` holds what the physics did each commanded period: "normal_force_n" (the true,
    noise-free force), "force_error_n", "wrench" (compensated, noise-free), "wrench_raw",
    "tcp_pos_m"; `retract_trace` the same for `move_to`'s periods.
    """

    def __init__(self, cell: Cell, params: EpisodeParams, seed: int = 0,
                 tool_mass_kg: Optional[float] = None):
        self.cell, self.params = cell, control.as_params(params, np, np.float64)
        self.twin = Twin(cell, seed=seed)
        # The twin's physics and sensor, not its policy's inputs or reward: the force for the
        # depth is scheduled over an episode, and a robot runs on past its end (the retract,
        # a calibration's many periods).
        self.twin.cfg = dataclasses.replace(
            cell.cfg, observe_depth_force_error=False,
            removal=dataclasses.replace(cell.cfg.removal, schedule_force=False))
        if tool_mass_kg is not None:
            self._set_tool_mass(float(tool_mass_kg))
        self.delay = int(self.params.sensor_delay_steps)
        self.trace: Dict[str, List] = {}
        self.retract_trace: Dict[str, List] = {}
        self.stopped = False
        self._tare = np.zeros(6)
        self._readings: List[np.ndarray] = []

    def _set_tool_mass(self, mass_kg: float) -> None:
        m, ids = self.twin.model, self.cell.ids
        below = [b for b in range(m.nbody) if descends(m, b, ids.tool_body)]
        if mass_kg <= 0:
            raise ValueError(f"tool_mass_kg must be > 0, got {mass_kg}")
        scale = mass_kg / float(sum(m.body_mass[b] for b in below))
        for b in below:
            m.body_mass[b] *= scale
            m.body_inertia[b] *= scale

    # -- the protocol -----------------------------------------------------------------------

    def zero_sensor(self) -> None:
        """The reading now less the episode's estimate of the tool's weight goes: as a real
        sensor tared in free air against its known payload."""
        site_rot = self.twin.data.site_xmat[self.cell.ids.ft_site].reshape(3, 3)
        self._tare = self._current() - self._weight(site_rot)

    def approach(self, start_pos_m, start_rot, speed_m_per_s, contact_force_n) -> None:
        """The first call starts the episode (the module's docstring); a later one is a
        guarded move: from `APPROACH_CLEARANCE_M` above the start along the tool at
        `speed_m_per_s` until the sensor's compensated force along the tool passes
        `contact_force_n` (or `APPROACH_CLEARANCE_M` past the start)."""
        if self.twin.state is not None:
            self._guarded_move(np.asarray(start_pos_m, np.float64),
                               np.asarray(start_rot, np.float64), speed_m_per_s,
                               contact_force_n)
            return
        self.twin.reset(self.params)
        twin = self.twin
        # the tared sensor: the raw reading whose compensation with the estimate is zero
        weight = self._weight(twin.data.site_xmat[self.cell.ids.ft_site].reshape(3, 3))
        bias, drift, noise = control.sensor_errors(twin.state, twin.noise, self.cell.cfg, np)
        self._readings = [weight] * MAX_SENSOR_DELAY_STEPS + [weight + bias + drift + noise]

    def _weight(self, site_rot) -> np.ndarray:
        """(6,) the raw wrench of the tool's weight as the episode's estimate has it, at the
        sensor orientation `site_rot`: what its compensation takes out exactly."""
        mass, com = control.tool_estimate(self.cell.consts, self.params)
        zero = np.zeros(3)  # what compensating a zero reading takes out, back
        return -np.concatenate(control.compensate_gravity(zero, zero, site_rot, mass, com, np))

    def command_pose(self, pos_m, rot) -> None:
        self._step(np.asarray(pos_m, np.float64), np.asarray(rot, np.float64), self.trace)

    def read(self) -> Reading:
        """The reading; the TCP's position in the loop's world, where the part is as taught:
        the twin's less the offset along the tool (see `_step`)."""
        d, ids = self.twin.data, self.cell.ids
        rot = d.site_xmat[ids.tcp_site].reshape(3, 3).copy()
        pos = d.site_xpos[ids.tcp_site] - self.params.offset_m * rot[:, 2]
        time_s = float(self.twin.state.step) * self.cell.cfg.control_period_s
        return Reading(self._current() - self._tare, pos, rot, time_s)

    def move_to(self, pos_m, rot) -> None:
        """A straight move at `RETRACT_SPEED_M_PER_S` (turning at `TURN_SPEED_RAD_PER_S`)
        to the pose, held `SETTLE_PERIODS`."""
        start = self.read()
        end, end_rot = np.asarray(pos_m, np.float64), np.asarray(rot, np.float64)
        period = self.cell.cfg.control_period_s
        turn = np.linalg.norm(rotations.rotvec_from_matrix(start.tcp_rot.T @ end_rot))
        moves = max(int(np.ceil(np.linalg.norm(end - start.tcp_pos_m)
                                / (RETRACT_SPEED_M_PER_S * period))),
                    int(np.ceil(turn / (TURN_SPEED_RAD_PER_S * period))), 1)
        for i in range(1, moves + 1 + SETTLE_PERIODS):
            f = min(i / moves, 1.0)
            self._step(start.tcp_pos_m + f * (end - start.tcp_pos_m),
                       rotations.interpolate(start.tcp_rot, end_rot, f), self.retract_trace)

    def _guarded_move(self, start, rot, speed_m_per_s, contact_force_n) -> None:
        axis = rot[:, 2]
        self.move_to(start - APPROACH_CLEARANCE_M * axis, rot)
        step = speed_m_per_s * self.cell.cfg.control_period_s
        mass, com = control.tool_estimate(self.cell.consts, self.params)
        for i in range(1, int(np.ceil(2 * APPROACH_CLEARANCE_M / step)) + 1):
            self._step(start + (i * step - APPROACH_CLEARANCE_M) * axis, rot,
                       self.retract_trace)
            reading = self.read()
            site_rot = self.twin.data.site_xmat[self.cell.ids.ft_site].reshape(3, 3)
            force = control.compensate_gravity(reading.wrench[:3], reading.wrench[3:],
                                               site_rot, mass, com, np)[0]
            if force[2] >= contact_force_n:
                return

    def stop(self) -> None:
        self.stopped = True

    # -- the twin ---------------------------------------------------------------------------

    def _current(self) -> np.ndarray:
        """The reading the sensor delivers now: the one `delay` periods old."""
        return self._readings[-1 - self.delay]

    def _step(self, pos, rot, trace: Dict[str, List]) -> None:
        twin, consts = self.twin, self.cell.consts
        axis = rot[:, 2]
        pressed = pos + self.params.offset_m * axis  # the part `offset_m` off its taught place
        state = twin.state
        # the head's centre over the undeformed part: the TCP less the head radius and the
        # depth below the last period's contact plane, back along the tool
        depth = float(np.dot(state.plate_point - pressed, state.plate_normal))
        centre = pressed - (consts.head_radius_m + depth) * axis
        _, _, _, info = twin.step_to_pose(pressed, rot, centre)
        bias, drift, noise = control.sensor_errors(twin.state, twin.noise, self.cell.cfg, np)
        self._readings = (self._readings + [info["wrench_raw"] + bias + drift + noise]
                          )[-(MAX_SENSOR_DELAY_STEPS + 1):]
        for key, value in (("normal_force_n", info["metrics"]["normal_force_n"]),
                           ("force_error_n", info["metrics"]["force_error_n"]),
                           ("wrench", info["wrench"]), ("wrench_raw", info["wrench_raw"]),
                           ("tcp_pos_m", twin.data.site_xpos[self.cell.ids.tcp_site].copy())):
            trace.setdefault(key, []).append(np.asarray(value, np.float64))

    def arrays(self, trace: Optional[Dict[str, List]] = None) -> Dict[str, np.ndarray]:
        """`trace` (default: the commanded periods') as arrays; with removal on, the part's
        removal at the end (`Twin.removal_fields`) joins it."""
        out = {k: np.asarray(v) for k, v in (self.trace if trace is None else trace).items()}
        if self.twin.state is not None and self.twin.state.removal is not None:
            from grind_mjx.twin.twin import removal_fields

            out.update(removal_fields(self.cell, self.twin.state))
        return out
