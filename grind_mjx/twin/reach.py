"""The arm's reach over the taught paths: IK start postures, the reach check along every
path, and the arm's stiffness at the TCP (numpy, C MuJoCo's kinematics)."""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from grind_mjx import control
from grind_mjx.task import constants


def arm_tcp_stiffness_n_per_m(m: mujoco.MjModel, ids, q: np.ndarray) -> float:
    """The arm's stiffness along world z at the TCP (N/m) in posture `q` (n,): its position
    servos' stiffnesses kp as joint springs, 1 / (J_z diag(1/kp) J_z^T). The servos give way by
    this in series with the part."""
    d = mujoco.MjData(m)
    d.qpos[ids.arm_qpos] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, None, ids.tcp_site)
    jz = jacp[2, ids.arm_dof]
    return float(1.0 / np.sum(jz ** 2 / m.actuator_gainprm[ids.arm_act, 0]))


def with_start_postures(m: mujoco.MjModel, ids, consts, q_home: np.ndarray, cfg,
                        names: Sequence[str], clearance_checked: Sequence[str] = ()):
    """`consts` with each part's start posture and its linearisation in the TCP's height (and,
    with the tool along the normal, in the press along the tool), solved from `q_home` (n,).
    Checks that the arm reaches every pose of an episode's taught path (its position and the
    tool's orientation of `cfg.tool_axis`): ValueError naming the pose, the tool's angle off
    vertical and the arm otherwise. For the parts named in `clearance_checked` it also checks
    that the tool's holder clears the part (`holder_clearance_m`)."""
    eps = 1e-4  # m: finite-difference step for the linearised height-to-posture map
    arm = cfg.robot.mjcf or cfg.robot.builtin
    clearance = ToolClearance(m, ids) if clearance_checked else None
    q_start, dq_dz, dq_dpress, start_z = [], [], [], []
    for part, name in enumerate(names):
        params = control.nominal_params(part)
        path = control.episode_path(consts, params, np)

        def pose(arc):
            rot = control.tool_rotation_at(consts, params, path, arc, cfg, np)
            axis = None if cfg.tool_axis == "vertical" else rot[:, 2]
            target = control.tcp_target(path.waypoints_m, path.cum_arc_m, arc,
                                        consts.nominal_press_m, np, axis, consts.head_radius_m)
            tilt = np.degrees(np.arccos(np.clip(-rot[2, 2], -1.0, 1.0)))
            return target, rot, f"tool {tilt:.1f} degrees off vertical, arm {arm!r}"

        start, rot, angle = pose(path.start_arc_m)
        where = f"the start of {name!r} ({angle})"
        q = q_home
        turns = (1.0,) if cfg.tool_axis == "vertical" else TURN_FRACTIONS
        for turn in turns:  # from the home posture, a tilted tool turned in stages
            q = solve_ik(m, ids, partial_turn(consts.rot_des, rot, turn), start, q, where)
        q_deeper = solve_ik(m, ids, rot, start - [0, 0, eps], q, where)
        if cfg.tool_axis != "vertical":
            dq_dpress.append((solve_ik(m, ids, rot, start + eps * rot[:, 2], q, where) - q) / eps)
        q_along = q
        for arc in np.arange(path.start_arc_m, path.start_arc_m + cfg.episode_travel_m,
                             PATH_CHECK_STEP_M)[1:]:
            target, rot, angle = pose(arc)
            where = f"the taught path of {name!r} at arc {arc:.3f} m ({angle})"
            q_along = solve_ik(m, ids, rot, target, q_along, where, iterations=40)
            if name in clearance_checked:
                clearance.check(consts, params, path, arc, rot, cfg, name)
        q_start.append(q)
        dq_dz.append((q - q_deeper) / eps)
        start_z.append(path_start_z(path))
    out = consts._replace(q_start=np.array(q_start), dq_dz=np.array(dq_dz),
                          start_z_m=np.array(start_z))
    return out._replace(dq_dpress=np.array(dq_dpress)) if dq_dpress else out


def path_start_z(path) -> float:
    """World z of the taught path's start point (m)."""
    return float(control.path_point(path.waypoints_m, path.cum_arc_m, path.start_arc_m, np)[2])


class ToolClearance:
    """Whether the tool's holder clears the part: each cylinder and sphere of the tool's body
    and its children other than the head (the housing, the spinning disc), against the
    tangent plane under the head. Exact for a flat part, conservative on a convex one."""

    def __init__(self, m: mujoco.MjModel, ids):
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        head = m.geom(constants.HEAD_GEOM).id
        rot_tcp = d.site_xmat[ids.tcp_site].reshape(3, 3)
        tool_bodies = {b for b in range(m.nbody) if descends(m, b, ids.tool_body)}
        self.head_radius_m = float(m.geom_size[head][0])
        self.geoms = []  # (name, centre (3,) and axis (3,) in the TCP frame from the head's
        # centre, radius, half length)
        for g in range(m.ngeom):
            if g == head or m.geom_bodyid[g] not in tool_bodies:
                continue
            kind = int(m.geom_type[g])
            if kind not in (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_SPHERE)):
                continue
            rel = rot_tcp.T @ (d.geom_xpos[g] - d.geom_xpos[head])
            axis = rot_tcp.T @ d.geom_xmat[g].reshape(3, 3)[:, 2]
            half = float(m.geom_size[g][1]) if kind == int(mujoco.mjtGeom.mjGEOM_CYLINDER) else 0.0
            self.geoms.append((m.geom(g).name, rel, axis, float(m.geom_size[g][0]), half))

    def clearance_m(self, rot, normal) -> tuple:
        """(the least distance (m, < 0: into the part) of the holder's geoms above the
        tangent plane with outward `normal` (3,) under a head of orientation `rot` (3, 3),
        the nearest geom's name)."""
        best = (np.inf, "")
        for name, rel, axis, radius, half in self.geoms:
            a = float((rot @ axis) @ normal)
            height = float((rot @ rel) @ normal) + self.head_radius_m
            gap = height - half * abs(a) - radius * np.sqrt(max(1.0 - a * a, 0.0))
            best = min(best, (gap, name))
        return best

    def check(self, consts, params, path, arc, rot, cfg, name: str) -> None:
        point = control.path_point(path.waypoints_m, path.cum_arc_m, arc, np)
        _, normal = control.part_contact(consts, params, point + [0, 0, consts.head_radius_m],
                                         consts.head_radius_m, np)
        gap, geom = self.clearance_m(rot, normal)
        if gap < 0:
            slope = np.degrees(np.arccos(np.clip(normal[2], -1.0, 1.0)))
            off = np.degrees(np.arccos(np.clip(-rot[:, 2] @ normal, -1.0, 1.0)))
            source = getattr(cfg, name).path if hasattr(cfg, name) else name
            raise ValueError(
                f"{name}: at arc {arc:.3f} m of the taught path on {source!r} the surface "
                f"slopes {slope:.1f} degrees and the tool's axis is {off:.1f} degrees off its "
                f"normal: the tool's {geom!r} would strike the part ({-gap * 1e3:.1f} mm "
                f"deep); hold the tool along the normal (tool_axis 'normal') or teach a "
                f"gentler path")


def descends(m: mujoco.MjModel, body: int, ancestor: int) -> bool:
    """Whether `body` is `ancestor` or lies below it in the model's tree."""
    while body > 0:
        if body == ancestor:
            return True
        body = int(m.body_parentid[body])
    return False


TURN_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
"""The start posture is solved with the tool turned from vertical to its start orientation in
these stages, each from the last: one solve from the home posture to a steeply tilted tool
can stall against a joint limit."""


def partial_turn(rot_from: np.ndarray, rot_to: np.ndarray, fraction: float) -> np.ndarray:
    """The rotation (3, 3) `fraction` of the way from `rot_from` to `rot_to` about their
    relative rotation's axis."""
    rel = rot_to @ rot_from.T
    angle = np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))
    if fraction >= 1.0 or angle < 1e-9:
        return rot_to if fraction >= 1.0 else rot_from
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = fraction * angle
    return (np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k) @ rot_from


PATH_CHECK_STEP_M = 0.005
"""Arc length between the points of a taught path at which `Cell.build` checks the arm's
reach (m)."""
IK_POSITION_TOLERANCE_M = 1e-4
IK_ORIENTATION_TOLERANCE_RAD = 1e-3


def solve_ik(m: mujoco.MjModel, ids, rot_des: np.ndarray, tcp_target_m: np.ndarray,
             q_seed: np.ndarray, where: str = "the target", iterations: int = 200) -> np.ndarray:
    """Joint positions (n,) within the servos' ranges placing the TCP at `tcp_target_m` (3,)
    with the orientation `rot_des` (3, 3), from `q_seed` (n,).

    Raises ValueError naming `where` and the `robot.*` fields to change if the target is out
    of the arm's reach (residual above 0.1 mm) or the arm cannot hold the tool's orientation
    there (above 1 mrad).
    """
    d = mujoco.MjData(m)
    d.qpos[ids.arm_qpos] = q_seed
    low, high = m.actuator_ctrlrange[ids.arm_act].T
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    for _ in range(iterations):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, ids.tcp_site)
        jac = np.vstack([jacp, jacr])[:, ids.arm_dof]
        rot = d.site_xmat[ids.tcp_site].reshape(3, 3)
        q = d.qpos[ids.arm_qpos]
        d.qpos[ids.arm_qpos] = np.clip(control.dls_ik(
            jac, tcp_target_m - d.site_xpos[ids.tcp_site],
            control.orientation_error(rot, rot_des, np), q, q, 1e-3, np), low, high)
    mujoco.mj_kinematics(m, d)
    residual = np.linalg.norm(tcp_target_m - d.site_xpos[ids.tcp_site])
    if residual > IK_POSITION_TOLERANCE_M:
        raise ValueError(f"robot: {where}, TCP {np.round(tcp_target_m, 4).tolist()} m, is out of "
                         f"the arm's reach within its joint ranges (IK residual "
                         f"{residual * 1e3:.2f} mm); move robot.base_pos_m, or start the IK "
                         f"nearer with robot.home_qpos_rad")
    twist = np.linalg.norm(control.orientation_error(
        d.site_xmat[ids.tcp_site].reshape(3, 3), rot_des, np))
    if twist > IK_ORIENTATION_TOLERANCE_RAD:
        raise ValueError(f"robot: at {where} the arm cannot hold the tool's orientation "
                         f"(orientation error {np.degrees(twist):.2f} degrees); change "
                         f"robot.tool_yaw_deg, robot.base_pos_m or robot.home_qpos_rad")
    return d.qpos[ids.arm_qpos].copy()
