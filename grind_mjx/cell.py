"""The grinding cell as both engines see it: model, ids, home posture and constants (no JAX).

`Cell.build(cfg)` validates the config, compiles the workpiece scene, resolves every MJCF name
to an id once, solves the home posture by IK and gathers the constants that the per-step
control semantics (`grind_mjx.control`) need.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import mujoco
import numpy as np

from grind_mjx import constants, control, workpieces
from grind_mjx.config import CellConfig, with_overrides

TOOL_ROT_DES = np.array([[np.sqrt(0.5), -np.sqrt(0.5), 0.0],
                         [-np.sqrt(0.5), -np.sqrt(0.5), 0.0],
                         [0.0, 0.0, -1.0]])
"""Commanded TCP orientation in the world: tool z pointing down, yaw as the Panda's home."""
Q_SEED = np.array([0.0, 0.1, 0.0, -2.3, 0.0, 2.4, np.pi / 4])
"""A joint configuration near the workpiece from which the home posture is solved (rad)."""


class CellConstants(NamedTuple):
    """Arrays the per-step control semantics read; numpy here, jax.numpy inside the MJX env."""

    waypoints_m: np.ndarray  # (N, 3)
    cum_arc_m: np.ndarray  # (N,)
    start_arc_m: float
    nominal_press_m: float  # taught indentation F_target / k_nominal (m)
    start_depth_m: float  # how far the taught path's start lies below the undeformed surface
    #                       (m): a chord's sagitta there on a curved part, 0 on a planar one
    q_home: np.ndarray  # (7,) posture at the start point, nominal press (rad)
    dq_per_press: np.ndarray  # (7,) d q_home / d press (rad/m), linearised
    rot_des: np.ndarray  # (3, 3)
    tool_mass_kg: float
    mount_mass_kg: float  # the spring-mounted workpiece body (sets the mount's damping)
    tool_com_site_m: np.ndarray  # (3,)
    ctrl_low: np.ndarray  # (7,)
    ctrl_high: np.ndarray  # (7,)


@dataclasses.dataclass(frozen=True)
class Ids:
    """Ids and addresses of the named MJCF elements (see `grind_mjx.constants`)."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_act: np.ndarray
    spindle_act: int
    workpiece_joint: int
    workpiece_qpos: int
    workpiece_dof: int
    contact_pair: int
    tool_body: int
    ft_site: int
    tcp_site: int
    force_adr: int
    torque_adr: int

    def force_torque(self, sensordata):
        """(force (3,), torque (3,)) of the F/T sensor from a sensordata vector (numpy or JAX)."""
        return (sensordata[self.force_adr:self.force_adr + 3],
                sensordata[self.torque_adr:self.torque_adr + 3])

    @classmethod
    def resolve(cls, m: mujoco.MjModel) -> "Ids":
        joints = [m.joint(n) for n in constants.ARM_JOINTS]
        wp = m.joint(constants.WORKPIECE_JOINT)
        return cls(
            arm_qpos=np.array([j.qposadr[0] for j in joints]),
            arm_dof=np.array([j.dofadr[0] for j in joints]),
            arm_act=np.array([m.actuator(n).id for n in constants.ARM_ACTUATORS]),
            spindle_act=m.actuator(constants.SPINDLE_ACTUATOR).id,
            workpiece_joint=wp.id,
            workpiece_qpos=int(wp.qposadr[0]),
            workpiece_dof=int(wp.dofadr[0]),
            contact_pair=m.pair(constants.CONTACT_PAIR).id,
            tool_body=m.body(constants.TOOL_BODY).id,
            ft_site=m.site(constants.FT_SITE).id,
            tcp_site=m.site(constants.TCP_SITE).id,
            force_adr=int(m.sensor_adr[m.sensor(constants.FORCE_SENSOR).id]),
            torque_adr=int(m.sensor_adr[m.sensor(constants.TORQUE_SENSOR).id]),
        )


@dataclasses.dataclass(frozen=True)
class Cell:
    """A compiled cell: config, workpiece, MuJoCo model, ids and control constants."""

    cfg: CellConfig
    workpiece: workpieces.Workpiece
    ids: Ids
    consts: CellConstants

    @property
    def model(self) -> mujoco.MjModel:
        return self.workpiece.model

    @classmethod
    def build(cls, workpiece: str = "planar", cfg: CellConfig | None = None,
              **overrides) -> "Cell":
        """Builds the cell for a workpiece; `overrides` are config fields (dotted for nested)."""
        cfg = cfg or CellConfig()
        cfg = with_overrides(cfg, {"workpiece": workpiece, **overrides}).validate()
        wp = workpieces.load(cfg)
        m = wp.model
        ids = Ids.resolve(m)
        cum_arc = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(wp.waypoints_m, axis=0), axis=1))])
        travel = wp.start_arc_m + cfg.feed_speed_m_per_s * cfg.control_period_s * cfg.episode_steps
        if travel > cum_arc[-1] + 1e-9:
            raise ValueError(
                f"feed_speed_m_per_s: an episode travels to arc length {travel:.4f} m but the "
                f"taught path is only {cum_arc[-1]:.4f} m long; lower feed_speed_m_per_s or "
                f"episode_steps, or teach a longer path")
        nominal_press = cfg.target_force_n / cfg.stiffness_nominal_n_per_m
        start = control.path_point(wp.waypoints_m, cum_arc, wp.start_arc_m, np)
        q_home = solve_ik(m, ids, start - [0, 0, nominal_press], Q_SEED)
        eps = 1e-4  # m: finite-difference step for the linearised offset-to-posture map
        q_deeper = solve_ik(m, ids, start - [0, 0, nominal_press + eps], q_home)
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        site_rot = data.site_xmat[ids.ft_site].reshape(3, 3)
        com_world = data.subtree_com[ids.tool_body]
        tool_com_site = site_rot.T @ (com_world - data.site_xpos[ids.ft_site])
        ctrl_range = m.actuator_ctrlrange[ids.arm_act]
        start_depth = float(wp.touch_tcp_z(start[0], start[1]) - start[2])
        consts = CellConstants(
            waypoints_m=wp.waypoints_m, cum_arc_m=cum_arc, start_arc_m=wp.start_arc_m,
            nominal_press_m=nominal_press, start_depth_m=start_depth, q_home=q_home,
            dq_per_press=(q_deeper - q_home) / eps, rot_des=TOOL_ROT_DES,
            tool_mass_kg=float(m.body_subtreemass[ids.tool_body]),
            mount_mass_kg=wp.geometry.mount_mass_kg, tool_com_site_m=tool_com_site,
            ctrl_low=ctrl_range[:, 0].copy(), ctrl_high=ctrl_range[:, 1].copy())
        return cls(cfg, wp, ids, consts)


def solve_ik(m: mujoco.MjModel, ids: Ids, tcp_target_m: np.ndarray, q_seed: np.ndarray,
             iterations: int = 200) -> np.ndarray:
    """Joint positions (7,) placing the TCP at `tcp_target_m` with the tool pointing down.

    Raises ValueError if the target is out of the arm's reach (residual above 0.1 mm).
    """
    d = mujoco.MjData(m)
    d.qpos[ids.arm_qpos] = q_seed
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    for _ in range(iterations):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, ids.tcp_site)
        jac = np.vstack([jacp, jacr])[:, ids.arm_dof]
        rot = d.site_xmat[ids.tcp_site].reshape(3, 3)
        q = d.qpos[ids.arm_qpos]
        d.qpos[ids.arm_qpos] = control.dls_ik(
            jac, tcp_target_m - d.site_xpos[ids.tcp_site],
            control.orientation_error(rot, TOOL_ROT_DES, np), q, q, 1e-3, np)
    mujoco.mj_kinematics(m, d)
    residual = np.linalg.norm(tcp_target_m - d.site_xpos[ids.tcp_site])
    if residual > 1e-4:
        raise ValueError(f"the TCP target {np.round(tcp_target_m, 4).tolist()} m is out of the "
                         f"arm's reach (IK residual {residual * 1e3:.2f} mm)")
    return d.qpos[ids.arm_qpos].copy()
