"""A `loop.Plan` from an exported policy and the cell it runs in, and the checks that the
robot's setup matches what the policy was trained for.

The cell is built here (`Cell.build`, MuJoCo's compiler for the part's surface, the taught
path and the tool's geometry); the loop itself needs none of it at run time.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np

from grind_mjx import control
from grind_mjx.deploy.loop import Plan, Safety
from grind_mjx.task.config import CellConfig
from grind_mjx.twin.cell import Cell

MATCHED_FIELDS = ("control_period_s", "physics_timestep_s", "episode_steps",
                  "feed_speed_m_per_s", "feed_acceleration_m_per_s2", "dz_max_m", "force_limit_n",
                  "torque_limit_nm", "tool_axis", "tool_lead_deg", "tool_tilt_deg",
                  "observation_mode", "history_length", "path_preview_steps",
                  "observe_sensor_delay", "observe_feed_speed", "observe_part_normal",
                  "observe_depth_force_error", "robot", "removal.schedule_force")
"""The config fields a robot's setup must share with the policy's training config: the
control period, the tool and its axis, and every field that shapes the observation."""

WORKSPACE_MARGIN_M = 0.03
"""The default workspace box: the pass's path, this much wider on every side (m)."""


def _field(cfg: CellConfig, dotted: str):
    value = cfg
    for name in dotted.split("."):
        value = getattr(value, name, None)
    return value


def check_compatible(policy_cfg: CellConfig, robot_cfg: CellConfig) -> None:
    """ValueError naming the first `MATCHED_FIELDS` entry on which the robot's config
    (`--env.*` of the twin, or the cell's) disagrees with the policy's."""
    for name in MATCHED_FIELDS:
        trained, given = _field(policy_cfg, name), _field(robot_cfg, name)
        if trained != given:
            raise ValueError(f"env.{name}: the policy was trained with {trained!r}, the robot's "
                             f"config has {given!r}; a policy runs only at the control period, "
                             "tool and observation it was trained with")


def workspace_box(cell: Cell, part: int, margin_m: float = WORKSPACE_MARGIN_M
                  ) -> Tuple[tuple, tuple]:
    """(low (3,), high (3,)): the box around the pass's taught path (its start to the end of
    an episode's travel), `margin_m` wider on every side (m, world)."""
    cfg = cell.cfg
    path = control.episode_path(cell.consts, control.nominal_params(part), np)
    arcs = np.linspace(float(path.start_arc_m), float(path.start_arc_m) + cfg.episode_travel_m,
                       64)
    points = np.array([control.path_point(path.waypoints_m, path.cum_arc_m, a, np)
                       for a in arcs])
    return (tuple(points.min(axis=0) - margin_m), tuple(points.max(axis=0) + margin_m))


def plan_for(policy_cfg: CellConfig, cell: Cell, part: str,
             tool_mass_kg: Optional[float] = None,
             tool_com_sensor_m: Optional[Sequence[float]] = None,
             sensor_delay_steps: int = 0, target_force_n: Optional[float] = None,
             safety: Optional[Safety] = None, relief=None) -> Plan:
    """The loop's plan for one pass over `part` of `cell` with a policy trained on
    `policy_cfg` (the cell's config must match it, `check_compatible`).

    `tool_mass_kg`, `tool_com_sensor_m`: the compensation's tool (default: the cell's MJCF
    tool; on a real cell, `calibrate.py fit`'s). `sensor_delay_steps`: the cell's delay from
    sensor to controller in control periods (what a policy trained with
    `observe_sensor_delay` is told). `safety`: the limits (default: `cfg.safety_force_n`,
    the `workspace_box`, half a period's lateness three times running, a 20 mm retract).
    `relief`: the part's relief terms (a procedural part's shape), default none.
    """
    check_compatible(policy_cfg, cell.cfg)
    cfg, consts = cell.cfg, cell.consts
    index = cell.part_index(part)
    delay = int(sensor_delay_steps)
    if not 0 <= delay <= control.sensing.MAX_SENSOR_DELAY_STEPS:
        raise ValueError(f"sensor_delay_steps must be a whole number of control periods in "
                         f"[0, {control.sensing.MAX_SENSOR_DELAY_STEPS}], got "
                         f"{sensor_delay_steps!r}")
    params = control.as_params(control.EpisodeParams(
        0.0, cfg.stiffness_nominal_n_per_m, float(np.mean(cfg.friction_range)),
        cfg.target_force_n if target_force_n is None else float(target_force_n), np.zeros(6),
        part=index, relief=relief, sensor_delay_steps=delay), np, np.float64)
    mass = consts.tool_mass_kg if tool_mass_kg is None else float(tool_mass_kg)
    com = (consts.tool_com_site_m if tool_com_sensor_m is None
           else np.asarray(tool_com_sensor_m, np.float64))
    if not mass > 0 or np.shape(com) != (3,):
        raise ValueError(f"tool: the mass must be > 0 kg and the centre of mass three numbers "
                         f"(m), got {mass!r} and {np.asarray(com).tolist()}")
    if safety is None:
        low, high = workspace_box(cell, index)
        safety = Safety(cfg.safety_force_n, low, high, 0.5 * cfg.control_period_s)
    return Plan(cfg, consts, params, mass, com, sensor_from_tcp(cell), safety.validate())


def _sites(cell: Cell):
    """(TCP position (3,), rotation (3, 3), sensor position, rotation), world, at the model's
    reference posture: both sites ride the tool, so any posture gives their relation."""
    import mujoco

    data = mujoco.MjData(cell.model)
    mujoco.mj_forward(cell.model, data)
    ids = cell.ids
    return (data.site_xpos[ids.tcp_site].copy(), data.site_xmat[ids.tcp_site].reshape(3, 3),
            data.site_xpos[ids.ft_site].copy(), data.site_xmat[ids.ft_site].reshape(3, 3))


def sensor_from_tcp(cell: Cell) -> np.ndarray:
    """(3, 3) the sensor frame's rotation in the TCP frame, from the cell's model."""
    _, tcp_rot, _, ft_rot = _sites(cell)
    return tcp_rot.T @ ft_rot


def sensor_in_tcp_m(cell: Cell) -> np.ndarray:
    """(3,) the sensor's origin in the TCP frame (m), from the cell's model."""
    tcp_pos, tcp_rot, ft_pos, _ = _sites(cell)
    return tcp_rot.T @ (ft_pos - tcp_pos)
