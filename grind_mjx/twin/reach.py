"""The arm's reach over the taught paths: IK start postures, the reach check along every
path, and the arm's stiffness at the TCP (numpy, C MuJoCo's kinematics)."""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from grind_mjx import control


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


def with_start_postures(m: mujoco.MjModel, ids, consts, q_home: np.ndarray, travel_m: float,
                        names: Sequence[str]):
    """`consts` with each part's start posture and its linearisation in the TCP's height,
    solved from `q_home` (n,). Checks that the arm reaches the whole taught path of an episode
    (`travel_m` of it), with the tool pointing down: ValueError naming the `robot.*` fields
    otherwise."""
    eps = 1e-4  # m: finite-difference step for the linearised height-to-posture map
    q_start, dq_dz, start_z = [], [], []
    for part, name in enumerate(names):
        path = control.episode_path(consts, control.nominal_params(part), np)
        start = control.path_point(path.waypoints_m, path.cum_arc_m, path.start_arc_m, np)
        press = np.array([0.0, 0.0, consts.nominal_press_m])
        q = solve_ik(m, ids, consts.rot_des, start - press, q_home, f"the start of {name!r}")
        q_deeper = solve_ik(m, ids, consts.rot_des, start - press - [0, 0, eps], q,
                            f"the start of {name!r}")
        q_along = q
        for arc in np.arange(path.start_arc_m, path.start_arc_m + travel_m, PATH_CHECK_STEP_M)[1:]:
            point = control.path_point(path.waypoints_m, path.cum_arc_m, arc, np)
            q_along = solve_ik(m, ids, consts.rot_des, point - press, q_along,
                               f"the taught path of {name!r} at arc {arc:.3f} m", iterations=40)
        q_start.append(q)
        dq_dz.append((q - q_deeper) / eps)
        start_z.append(start[2])
    return consts._replace(q_start=np.array(q_start), dq_dz=np.array(dq_dz),
                           start_z_m=np.array(start_z))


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
        raise ValueError(f"robot: at {where} the arm cannot hold the tool pointing down "
                         f"(orientation error {np.degrees(twist):.2f} degrees); change "
                         f"robot.tool_yaw_deg, robot.base_pos_m or robot.home_qpos_rad")
    return d.qpos[ids.arm_qpos].copy()
