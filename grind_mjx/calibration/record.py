"""The recording routine that a cell's parameters are fitted from (`calibrate.py record`):
numpy and the robot protocol only, so it runs where the deploy loop runs.

On any `Robot`, at the taught start of the part's path:
1. the guarded approach (the twin's episode starts here);
2. free air: the tool lifted off and held still in `FREE_AIR_TILTS_DEG` orientations, each
   `HOLD_PERIODS` periods, for the tool's mass, centre of mass, the sensor's bias and noise;
3. a slow press and release at the start, with steps in the middle, for the contact's
   stiffness and the sensor's delay: a guarded approach, a ramp deeper until the force
   reaches `PRESS_FORCE_FACTOR` x the target, `PRESS_STEPS` steps of +-a quarter of that
   depth held `STEP_PERIODS` periods each, and a ramp back off the part;
4. one pass of the taught path at the taught press, without compensation;
5. free air again in the first orientation, for the bias's drift.
Every control period it logs the robot's time, the phase, the commanded normal offset (m,
+ into the part, along the tool from the taught touching pose at the start, or the taught
press in the pass), the measured TCP pose and the raw wrench.
"""

from __future__ import annotations

from typing import Dict, List, NamedTuple

import numpy as np

from grind_mjx import control
from grind_mjx.deploy.loop import Plan, start_pose
from grind_mjx.deploy.robot import Robot
from grind_mjx.task.config import APPROACH_CONTACT_FRACTION
from grind_mjx.task.scalar_surface import ScalarSurface

PHASES = ("free_air", "press", "pass")
FREE_AIR_TILTS_DEG = ((0.0, 0.0), (45.0, 0.0), (-45.0, 0.0), (0.0, 45.0), (0.0, -45.0))
"""The free-air orientations: the tool at the start turned (about world x, about world y)."""
FREE_AIR_LIFT_M = 0.03
"""How far above the start the free-air poses are held (m)."""
HOLD_PERIODS = 150
"""Control periods each free-air pose is held and logged."""
PRESS_SPEED_M_PER_S = 0.002
PRESS_FORCE_FACTOR = 2.0
PRESS_MAX_DEPTH_M = 0.02
PRESS_STEPS = 16
STEP_PERIODS = 10
RELEASE_M = 0.005
"""How far past the landing the press's release lifts the head (m)."""


class Recording(NamedTuple):
    """A recorded pass: N control periods."""

    time_s: np.ndarray
    """(N,) the robot's clock (s)."""
    phase: List[str]
    """(N,) each period's phase, one of `PHASES`."""
    offset_m: np.ndarray
    """(N,) the commanded normal offset (m, + into the part)."""
    tcp_pos_m: np.ndarray
    """(N, 3) the measured TCP position, world (m)."""
    tcp_rot: np.ndarray
    """(N, 3, 3) the measured TCP orientation."""
    wrench: np.ndarray
    """(N, 6) the raw wrench, sensor frame (N, N m), the tool's weight included."""
    sensor_from_tcp: np.ndarray
    """(3, 3) the sensor frame in the TCP's."""
    control_period_s: float
    target_force_n: float


def _tilted(rot: np.ndarray, about_x_deg: float, about_y_deg: float) -> np.ndarray:
    a, b = np.radians(about_x_deg), np.radians(about_y_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    return ry @ rx @ rot


def record(plan: Plan, robot: Robot, seed: int = 0) -> Recording:
    """Runs the routine (the module's docstring) on `robot` over `plan`'s part; `seed` draws
    the press's steps. The robot is stopped at the end, whatever happened."""
    cfg, consts = plan.cfg, plan.consts
    target = float(plan.params.target_force_n)
    surface = ScalarSurface(consts.bank, plan.params.part, plan.params.relief)
    state = control.initial_control_state(plan.params, consts, cfg, np)
    start, rot = start_pose(plan, state, surface)
    axis = rot[:, 2]
    rows: Dict[str, list] = {k: [] for k in ("time_s", "phase", "offset_m", "tcp_pos_m",
                                             "tcp_rot", "wrench")}

    def period(pos, r, phase, offset):
        robot.command_pose(pos, r)
        reading = robot.read()
        for key, value in (("time_s", reading.time_s), ("phase", phase),
                           ("offset_m", offset), ("tcp_pos_m", reading.tcp_pos_m),
                           ("tcp_rot", reading.tcp_rot), ("wrench", reading.wrench)):
            rows[key].append(value)
        return reading

    def force_along_tool(reading):
        site_rot = reading.tcp_rot @ plan.sensor_from_tcp
        w = np.asarray(reading.wrench, np.float64)
        return float(control.compensate_gravity(w[:3], w[3:], site_rot, plan.tool_mass_kg,
                                                plan.tool_com_sensor_m, np)[0][2])

    def free_air(tilts):
        for tilt in tilts:
            pose = (start - FREE_AIR_LIFT_M * axis, _tilted(rot, *tilt))
            robot.move_to(*pose)
            for _ in range(HOLD_PERIODS):
                period(*pose, "free_air", -FREE_AIR_LIFT_M)

    approach = (plan.approach_speed_m_per_s, APPROACH_CONTACT_FRACTION * target)
    try:
        robot.approach(start, rot, *approach)
        here = robot.read()
        robot.move_to(here.tcp_pos_m - (FREE_AIR_LIFT_M + _depth(here, start, axis)) * axis, rot)
        free_air(FREE_AIR_TILTS_DEG)
        robot.move_to(start - FREE_AIR_LIFT_M * axis, rot)
        robot.approach(start, rot, *approach)
        _press(plan, start, rot, robot.read(), period, force_along_tool, seed)
        robot.approach(start, rot, *approach)
        for _ in range(cfg.episode_steps):
            state = control.apply_action(state, 0.0, cfg, np)
            pos, r = control.tcp_command(consts, state, cfg, np, surface)
            period(pos, r, "pass", float(consts.nominal_press_m + state.press_m))
            state = state._replace(step=state.step + 1)
        here = robot.read()
        robot.move_to(here.tcp_pos_m - (FREE_AIR_LIFT_M + _depth(here, start, axis)) * axis, rot)
        free_air(FREE_AIR_TILTS_DEG[:1])
    finally:
        robot.stop()
    return Recording(np.asarray(rows["time_s"], float), rows["phase"],
                     np.asarray(rows["offset_m"], float), np.asarray(rows["tcp_pos_m"], float),
                     np.asarray(rows["tcp_rot"], float), np.asarray(rows["wrench"], float),
                     np.asarray(plan.sensor_from_tcp, float), float(cfg.control_period_s),
                     target)


def _depth(reading, start, axis) -> float:
    """How far the TCP is past the taught touching pose along the tool (m)."""
    return max(float(np.dot(reading.tcp_pos_m - start, axis)), 0.0)


def _press(plan: Plan, start, rot, landing, period, force_along_tool, seed: int) -> None:
    """The press phase, from the `landing` reading of a guarded approach at the start (see
    the module's docstring)."""
    axis = rot[:, 2]
    target = float(plan.params.target_force_n)
    step = PRESS_SPEED_M_PER_S * plan.cfg.control_period_s
    offset = top = float(np.dot(landing.tcp_pos_m - start, axis))
    while offset < top + PRESS_MAX_DEPTH_M:  # deeper until the force is enough
        offset += step
        if force_along_tool(period(start + offset * axis, rot, "press", offset)) >= (
                PRESS_FORCE_FACTOR * target):
            break
    deepest = offset
    middle, swing = 0.5 * (top + deepest), 0.25 * (deepest - top)
    levels = np.random.default_rng(seed).choice([-1.0, 1.0], PRESS_STEPS)
    for level in levels:
        for _ in range(STEP_PERIODS):
            period(start + (middle + level * swing) * axis, rot, "press", middle + level * swing)
    offset = middle
    while offset > top - RELEASE_M:
        offset -= step
        period(start + offset * axis, rot, "press", offset)
