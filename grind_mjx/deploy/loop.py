"""The control loop that runs an exported policy on a robot: numpy and `grind_mjx.control`
only, no JAX and no MuJoCo, so it runs on a robot's PC.

    result = loop.run(plan, robot, policy.act_one, real_time=True)

Per control period, in this order (the semantics training used, `grind_mjx.control`):
1. read the raw wrench and the TCP pose (`Robot.read`);
2. compensate the tool's weight with the plan's tool estimate, at the sensor's orientation
   when the reading was taken (`Plan.sensor_delay_steps` periods back);
3. build the observation as training did (`control.observe`: the wrench history, the
   path preview and every optional input of the policy's config);
4. check the safety limits (`Safety`); a stop retracts the tool;
5. the policy's action, dz = clip(action) x dz_max along the tool (`control.apply_action`);
6. the next TCP pose along the taught path (`control.tcp_command`), commanded to the robot.

Before the first period the loop zeroes the sensor in free air (with `Plan.tare`) and runs
the guarded approach (`Robot.approach`); after the
last, or at a stop, it retracts the tool along its axis (`retract_distance_m`) and stops the
robot. A Ctrl-C (KeyboardInterrupt) anywhere in the periods is a stop like the others.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Dict, List, NamedTuple, Optional

import numpy as np

from grind_mjx import control
from grind_mjx.control import ControlState, EpisodeParams
from grind_mjx.deploy.robot import Reading, Robot
from grind_mjx.task.config import APPROACH_CONTACT_FRACTION, CellConfig
from grind_mjx.task.scalar_surface import ScalarSurface

STOP_REASONS = ("force limit", "workspace", "watchdog", "interrupt")
"""Why a run stops before its last period (`Result.stop_reason`)."""
TARE_LIFT_M = 0.03
"""How far above the path's start the sensor is zeroed with `Plan.tare` (m)."""


@dataclasses.dataclass(frozen=True)
class Safety:
    """The loop's limits; each stop is logged and retracts the tool."""

    force_limit_n: float
    """Stop when the measured normal force's magnitude passes this (N)."""
    workspace_low_m: tuple
    """(3,) the workspace box's lower corner, world (m): stop when the measured TCP leaves
    the box, and never command a pose outside it."""
    workspace_high_m: tuple
    """(3,) its upper corner (m)."""
    late_tolerance_s: float
    """A period is late when its command goes out more than this after the period began (s)."""
    max_late_periods: int = 3
    """The watchdog stops the run after this many late periods in a row."""
    retract_m: float = 0.02
    """How far the tool retracts along its axis at the end or a stop (m), beyond the part's
    compression at the last force measured (`retract_distance_m`)."""

    def validate(self) -> "Safety":
        low, high = np.asarray(self.workspace_low_m, float), np.asarray(self.workspace_high_m,
                                                                         float)
        if low.shape != (3,) or high.shape != (3,) or not np.all(low < high):
            raise ValueError(f"workspace box: low {list(low)} must be below high {list(high)} "
                             "in x, y and z (m)")
        for name in ("force_limit_n", "late_tolerance_s", "retract_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"safety {name} must be > 0, got {getattr(self, name)!r}")
        if int(self.max_late_periods) < 1:
            raise ValueError(f"safety max_late_periods must be >= 1, got "
                             f"{self.max_late_periods!r}")
        return self


class Plan(NamedTuple):
    """What the loop needs besides the robot and the policy, as numpy values
    (`grind_mjx.deploy.plan.plan_for` builds it from a policy and its cell)."""

    cfg: CellConfig
    """The policy's training config: control period, observation, dz_max, tool axis."""
    consts: object
    """The cell's `CellConstants`: the part's surface, its taught path, the head radius."""
    params: EpisodeParams
    """The pass: its part, relief and target force; `sensor_delay_steps` the cell's known
    delay (what the policy is told with `observe_sensor_delay`); no offset, bias or noise
    (those are the real cell's)."""
    tool_mass_kg: float
    """The tool's mass below the sensor that the compensation subtracts (kg)."""
    tool_com_sensor_m: np.ndarray
    """(3,) its centre of mass in the sensor frame (m)."""
    sensor_from_tcp: np.ndarray
    """(3, 3) the sensor frame's rotation in the TCP's: R_sensor = R_tcp sensor_from_tcp."""
    safety: Safety
    approach_speed_m_per_s: float = 0.005
    """The guarded approach's speed along the tool (m/s)."""
    tare: bool = False
    """Zero the sensor in free air, `TARE_LIFT_M` above the start, before the approach
    (`Robot.zero_sensor`): a real sensor's bias goes; the twin's sensor stays as training's."""


class Result(NamedTuple):
    """A run: its per-period trace, and how it ended."""

    trace: Dict[str, np.ndarray]
    """Per control period T: "obs" (T, obs) the observation the action came from, "action"
    (T,) the applied action (before clipping), "tcp_cmd_pos_m" (T, 3) and "tcp_cmd_rot"
    (T, 3, 3) the pose commanded, then at the period's end "wrench_raw" (T, 6) the reading,
    "wrench" (T, 6) compensated, "tcp_pos_m" (T, 3), "tcp_rot" (T, 3, 3), "normal_force_n"
    (T,) the measured force along the part's normal, "force_error_n" (T,) it less the target,
    and "lateness_s" (T,) how long after the period began its command went out."""
    stop_reason: Optional[str]
    """None (the pass ran to its end) or one of `STOP_REASONS`."""
    stop_period: Optional[int]
    """The period index at which it stopped (None without a stop)."""
    stop_message: Optional[str]


class _Sensing:
    """The loop's sensing state: the sensor's orientations over the last delay + 1 readings."""

    def __init__(self, plan: Plan, first: Reading):
        self.plan = plan
        self.delay = int(plan.params.sensor_delay_steps)
        self.rotations = [self.sensor_rot(first)] * (self.delay + 1)

    def sensor_rot(self, reading: Reading) -> np.ndarray:
        return reading.tcp_rot @ self.plan.sensor_from_tcp

    def compensate(self, reading: Reading):
        """The reading's wrench less the tool's weight (force (3,), torque (3,)), at the
        sensor's orientation when the reading was taken: `delay` readings back."""
        self.rotations = [self.sensor_rot(reading)] + self.rotations[:-1]
        plan = self.plan
        w = np.asarray(reading.wrench, np.float64)
        return control.compensate_gravity(w[:3], w[3:], self.rotations[-1], plan.tool_mass_kg,
                                          np.asarray(plan.tool_com_sensor_m, np.float64), np)


def _part_normal(plan: Plan, state: ControlState, surface) -> np.ndarray:
    """The part model's outward normal (3,), world, under the commanded head at the end of the
    period `state.step` (the undeformed part, as taught: training's is the deflected part's,
    which a cell cannot see)."""
    return control.plate_at(plan.consts, state, 1.0, 0.0, plan.cfg, np, surface)[1]


def _observe(plan: Plan, state: ControlState, sensing: _Sensing, reading: Reading, normal,
             surface):
    """(obs, state with the reading in its history, compensated wrench (6,), normal force N)."""
    cfg = plan.cfg
    force_c, torque_c = sensing.compensate(reading)
    wrench = control.normalised_wrench(force_c, torque_c, cfg, np)
    state = state._replace(wrench_history=control.push_newest(state.wrench_history, wrench, 1,
                                                              np))
    site_rot = sensing.sensor_rot(reading)
    into_part = (control.to_frame(site_rot, -normal)
                 if cfg.observe_part_normal and normal is not None else None)
    obs = control.observe(wrench, state, cfg, np, into_part)
    normal = np.array([0.0, 0.0, 1.0]) if normal is None else normal
    normal_force = float(control.force_along_normal(force_c, site_rot, normal, np))
    return obs, state, np.concatenate([force_c, torque_c]), normal_force


def start_pose(plan: Plan, state: ControlState, surface):
    """(position (3,), rotation (3, 3)): the pose at the path's start with the head just
    touching the taught part, where the guarded approach ends."""
    touching = state._replace(step=state.step - 1,
                              press_m=state.press_m - plan.consts.nominal_press_m)
    return control.tcp_command(plan.consts, touching, plan.cfg, np, surface)


def retract_distance_m(plan: Plan, normal_force_n: float) -> float:
    """How far the tool retracts (m): `Safety.retract_m` plus the part's compression at the
    last measured force on the softest part the policy was trained for, so that a stop
    at a high force still lifts the head off."""
    softest = min(plan.cfg.stiffness_range_n_per_m)
    return plan.safety.retract_m + max(float(normal_force_n), 0.0) / softest


def _outside(box: Safety, pos) -> bool:
    return bool(np.any(pos < np.asarray(box.workspace_low_m))
                or np.any(pos > np.asarray(box.workspace_high_m)))


def run(plan: Plan, robot: Robot, act: Callable[[np.ndarray], np.ndarray],
        real_time: bool = False, clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep) -> Result:
    """Runs one pass of `plan` on `robot` with the policy `act` (obs (obs,) -> action (1,),
    e.g. `NumpyPolicy.act_one`); see the module's docstring for the order of each period.

    `real_time`: hold the control period with `clock` and `sleep` (a robot that paces
    itself, or a simulated one run as fast as it goes, leaves it off). Lateness is measured
    either way: from the period's start (its tick in real time, else when the loop began
    it) to its command; the watchdog counts late periods in real time only.
    Returns the `Result`; the robot has retracted and stopped whatever happened, an error
    included (which is raised after).
    """
    cfg, consts, safety = plan.cfg, plan.consts, plan.safety
    period = cfg.control_period_s
    surface = ScalarSurface(consts.bank, plan.params.part, plan.params.relief)
    state = control.initial_control_state(plan.params, consts, cfg, np)
    rows: Dict[str, List] = {k: [] for k in (
        "obs", "action", "tcp_cmd_pos_m", "tcp_cmd_rot", "wrench_raw", "wrench", "tcp_pos_m",
        "tcp_rot", "normal_force_n", "force_error_n", "lateness_s")}
    stop_reason = stop_period = stop_message = None
    target = float(plan.params.target_force_n)
    pos, rot = start_pose(plan, state, surface)
    last, late_in_row, k, normal_force = None, 0, 0, 0.0
    try:
        if plan.tare:
            robot.move_to(pos - TARE_LIFT_M * rot[:, 2], rot)
            robot.zero_sensor()
        robot.approach(pos, rot, plan.approach_speed_m_per_s,
                       APPROACH_CONTACT_FRACTION * target)
        last = reading = robot.read()
        sensing = _Sensing(plan, reading)
        obs, state, _, _ = _observe(plan, state, sensing, reading, None, surface)
        t0 = clock()
        for k in range(cfg.episode_steps):
            began = t0 + k * period if real_time else clock()
            action = float(np.asarray(act(obs), np.float64).reshape(-1)[0])
            applied = float(control.applied_action(state, action, cfg, np))
            state = control.apply_action(state, action, cfg, np)
            pos, rot = control.tcp_command(consts, state, cfg, np, surface)
            if _outside(safety, pos):
                stop_reason, stop_message = "workspace", (
                    f"period {k}: the commanded TCP {np.round(pos, 4).tolist()} m is outside "
                    f"the workspace box; not sent")
                break
            robot.command_pose(pos, rot)
            lateness = clock() - began
            rows["obs"].append(obs)
            rows["action"].append(applied)
            rows["tcp_cmd_pos_m"].append(pos)
            rows["tcp_cmd_rot"].append(rot)
            rows["lateness_s"].append(lateness)
            if real_time and clock() < t0 + (k + 1) * period:
                sleep(t0 + (k + 1) * period - clock())
            normal = _part_normal(plan, state, surface)
            last = reading = robot.read()
            state = state._replace(step=state.step + 1)
            obs, state, wrench, normal_force = _observe(plan, state, sensing, reading, normal,
                                                        surface)
            for key, value in (("wrench_raw", reading.wrench), ("wrench", wrench),
                               ("tcp_pos_m", reading.tcp_pos_m), ("tcp_rot", reading.tcp_rot),
                               ("normal_force_n", normal_force),
                               ("force_error_n", normal_force - target)):
                rows[key].append(np.array(value, np.float64))
            if state.landed is not None:  # the guarded approach that training modelled
                state = state._replace(landed=state.landed | (
                    normal_force >= APPROACH_CONTACT_FRACTION * target))
            # late only against the clock the loop keeps: off real time nothing waits on
            # the command, and a busy host would stop a simulated pass for nothing
            late_in_row = late_in_row + 1 if real_time and lateness > safety.late_tolerance_s \
                else 0
            if abs(normal_force) > safety.force_limit_n:
                stop_reason, stop_message = "force limit", (
                    f"period {k}: normal force {normal_force:.2f} N past the limit "
                    f"{safety.force_limit_n} N")
            elif _outside(safety, reading.tcp_pos_m):
                stop_reason, stop_message = "workspace", (
                    f"period {k}: the TCP {np.round(reading.tcp_pos_m, 4).tolist()} m left "
                    "the workspace box")
            elif late_in_row >= safety.max_late_periods:
                stop_reason, stop_message = "watchdog", (
                    f"period {k}: {late_in_row} late periods in a row (the last "
                    f"{lateness * 1e3:.2f} ms, the tolerance {safety.late_tolerance_s * 1e3:.2f}"
                    " ms)")
            if stop_reason:
                break
    except KeyboardInterrupt:
        stop_reason, stop_message = "interrupt", (f"period {k}: interrupted (Ctrl-C)" if last
                                                  else "interrupted (Ctrl-C) before contact")
    finally:
        try:
            if last is not None:  # in contact, or near it: lift off along the tool
                lift = retract_distance_m(plan, normal_force) * last.tcp_rot[:, 2]
                robot.move_to(last.tcp_pos_m - lift, last.tcp_rot)
        finally:
            robot.stop()
    stop_period = k if stop_reason else None
    return Result(_arrays(rows), stop_reason, stop_period, stop_message)


def _arrays(rows: Dict[str, List]) -> Dict[str, np.ndarray]:
    """The trace's rows as arrays, every one cut to the periods that completed (a stop or an
    interrupt between a command and its reading leaves the command's row longer)."""
    count = len(rows["normal_force_n"])
    return {key: np.asarray(values[:count], np.float64) for key, values in rows.items()}
