"""The cell's MuJoCo model, assembled from its parts with MjSpec: the scene (assets/cell.xml),
the arm (`CellConfig.robot`), the F/T sensor and head at the arm's flange
(assets/grinding_tool.xml) and the spring-mounted contact plate (assets/workpiece.xml).

Both engines use the one compiled model: the twin steps it in C MuJoCo, the MJX environment
puts it on its device. Every fact of the arm that the code needs (its joints, servos and home
posture) is resolved here, by name, and a user's file that lacks one raises a ValueError that
names the `robot.*` field before anything else is built.
"""

from __future__ import annotations

import os
from typing import NamedTuple, Tuple

import mujoco
import numpy as np

from grind_mjx.task import constants
from grind_mjx.task.robot_config import BUILTIN_ARMS, RobotConfig

ARM_PREFIX = "arm/"
"""The arm's element names in the compiled cell: its own names behind this prefix."""
_MOVING_JOINTS = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)


class ArmFacts(NamedTuple):
    """What the cell knows of its arm, as names in the compiled model (`ARM_PREFIX`)."""

    joints: Tuple[str, ...]  # (n,) base to flange
    actuators: Tuple[str, ...]  # (n,) position servos, one per joint, same order
    home_qpos_rad: np.ndarray  # (n,) the IK's seed near the work (rad, m for a slide)


def build(robot: RobotConfig) -> Tuple[mujoco.MjModel, ArmFacts]:
    """The compiled cell with `robot`'s arm, and the arm's facts; ValueError naming the
    `robot.*` field for a file that does not parse or compile, or lacks a named element."""
    arm, alone = _parse(robot)
    flange_body, flange_kind = _flange(arm, robot)
    joints = _chain_joints(arm, flange_body, robot)
    home = _home_posture(alone, joints, robot)
    actuators = _servos(arm, alone, joints, robot)
    _make_visual_and_compensated(arm)
    for key in list(arm.keys):  # keyframes of the arm alone do not fit the cell's qpos
        arm.delete(key)

    cell = mujoco.MjSpec.from_file(constants.SCENE_XML)
    _take_options(cell, arm)
    cell.attach(arm, frame=cell.worldbody.add_frame(pos=list(robot.base_pos_m)),
                prefix=ARM_PREFIX)
    tool = mujoco.MjSpec.from_file(constants.TOOL_XML)
    flange = ARM_PREFIX + robot.flange_name
    if flange_kind == "site":
        cell.attach(tool, site=cell.site(flange), prefix=constants.TOOL_PREFIX)
    else:
        mount = cell.frame(flange) if flange_kind == "frame" else cell.body(flange).add_frame()
        cell.attach(tool, frame=mount, prefix=constants.TOOL_PREFIX)
    cell.attach(mujoco.MjSpec.from_file(constants.WORKPIECE_XML),
                frame=cell.worldbody.add_frame(), prefix=constants.WORKPIECE_PREFIX)
    try:
        model = cell.compile()
    except ValueError as exc:
        raise ValueError(f"robot: the cell with the arm of {robot.mjcf_path!r} does not "
                         f"compile: {exc}") from None
    return model, ArmFacts(tuple(ARM_PREFIX + j for j in joints),
                           tuple(ARM_PREFIX + a for a in actuators), home)


def _take_options(cell: mujoco.MjSpec, arm: mujoco.MjSpec) -> None:
    """The arm's options set to the cell's, so that the cell's hold without an attach conflict
    (the solver, timestep and gravity are the cell's, whatever the arm's file says)."""
    for name in dir(cell.option):
        value = getattr(cell.option, name)
        if not name.startswith("_") and not callable(value):
            setattr(arm.option, name, value)


def _parse(robot: RobotConfig) -> Tuple[mujoco.MjSpec, mujoco.MjModel]:
    """The arm's spec, and the arm compiled on its own (its joint ranges in radians whatever
    the file's compiler angle, its keyframes)."""
    field = "robot.mjcf" if robot.mjcf else "robot.builtin"
    try:
        arm = mujoco.MjSpec.from_file(robot.mjcf_path)
        alone = arm.compile()
    except ValueError as exc:
        raise ValueError(f"{field}: {robot.mjcf_path!r} is not an MJCF model that compiles: "
                         f"{exc}") from None
    return arm, alone


def _flange(arm: mujoco.MjSpec, robot: RobotConfig) -> Tuple[str, str]:
    """(the name of the body that carries the flange, and what the flange is: "site",
    "frame" or "body")."""
    name = robot.flange_name
    for kind, element in (("site", arm.site(name)), ("frame", arm.frame(name))):
        if element is not None:
            return element.parent.name, kind
    if arm.body(name) is not None and name != "world":
        return name, "body"
    raise ValueError(f"robot.flange: {robot.mjcf_path!r} has no body, site or frame {name!r};"
                     f" its bodies: {[b.name for b in arm.bodies if b.name != 'world']}, its "
                     f"sites: {[s.name for s in arm.sites]}")


def _chain_joints(arm: mujoco.MjSpec, flange_body: str, robot: RobotConfig) -> Tuple[str, ...]:
    """The arm's joints: `robot.joints`, or every joint from the world to the flange."""
    if robot.joints:
        for i, name in enumerate(robot.joints):
            if arm.joint(name) is None:
                raise ValueError(f"robot.joints[{i}]: {robot.mjcf_path!r} has no joint {name!r};"
                                 f" its joints: {[j.name for j in arm.joints]}")
        names = tuple(robot.joints)
    else:
        chain = []
        body = arm.body(flange_body)
        while body is not None and body.name != "world":
            chain = [j.name for j in body.joints] + chain
            body = body.parent
        names = tuple(chain)
    for name in names:
        if not name or arm.joint(name).type not in _MOVING_JOINTS:
            raise ValueError(f"robot.joints: every arm joint must be a named hinge or slide; "
                             f"{name or 'an unnamed joint'!r} on the chain to the flange is "
                             f"{arm.joint(name).type.name if name else 'unnamed'}")
    if not names:
        raise ValueError(f"robot.flange: no joint moves {robot.flange_name!r} in "
                         f"{robot.mjcf_path!r}")
    return names


def _home_posture(model: mujoco.MjModel, joints: Tuple[str, ...],
                  robot: RobotConfig) -> np.ndarray:
    """`robot.home_qpos_rad`, the built-in's, the file's keyframe "home", or qpos0."""
    if robot.home_qpos_rad:
        home = np.asarray(robot.home_qpos_rad, float)
    elif robot.is_builtin:
        home = np.asarray(BUILTIN_ARMS[robot.builtin].home_qpos_rad, float)
    else:
        qpos = model.qpos0
        for k in range(model.nkey):
            if model.key(k).name == "home":
                qpos = model.key_qpos[k]
        home = np.array([qpos[model.joint(j).qposadr[0]] for j in joints])
    if len(home) != len(joints):
        raise ValueError(f"robot.home_qpos_rad must hold one value per arm joint "
                         f"({len(joints)}: {list(joints)}), got {len(home)}")
    return home


def _per_joint(robot: RobotConfig, name: str, count: int) -> np.ndarray:
    values = np.asarray(getattr(robot, name), float)
    if len(values) not in (1, count):
        raise ValueError(f"robot.{name} needs one value or one per arm joint ({count}), got "
                         f"{len(values)}")
    return np.broadcast_to(values, (count,))


def _is_position_servo(act) -> bool:
    return (act.trntype == mujoco.mjtTrn.mjTRN_JOINT
            and act.gaintype == mujoco.mjtGain.mjGAIN_FIXED
            and act.biastype == mujoco.mjtBias.mjBIAS_AFFINE
            and act.gainprm[0] > 0 and act.biasprm[1] == -act.gainprm[0])


def _servos(arm: mujoco.MjSpec, alone: mujoco.MjModel, joints: Tuple[str, ...],
            robot: RobotConfig) -> Tuple[str, ...]:
    """The arm's position servos, one per joint: `robot.actuators`, the file's, or added. An
    added servo's range is its joint's (`alone`: the arm compiled, so in radians), or for an
    unranged joint +-2 pi rad (+-1 m for a slide)."""
    if robot.actuators:
        if len(robot.actuators) != len(joints):
            raise ValueError(f"robot.actuators must name one position servo per arm joint "
                             f"({len(joints)}: {list(joints)}), got {len(robot.actuators)}")
        for i, (name, joint) in enumerate(zip(robot.actuators, joints)):
            act = arm.actuator(name)
            if act is None:
                raise ValueError(f"robot.actuators[{i}]: {robot.mjcf_path!r} has no actuator "
                                 f"{name!r}; its actuators: {[a.name for a in arm.actuators]}")
            if not _is_position_servo(act) or act.target != joint:
                raise ValueError(f"robot.actuators[{i}]: {name!r} must be a position servo "
                                 f"(<position>) on joint {joint!r}")
        return tuple(robot.actuators)
    kp, kv, limit = (_per_joint(robot, n, len(joints)) for n in
                     ("servo_kp_n_m_per_rad", "servo_kv_n_m_s_per_rad", "servo_torque_limit_n_m"))
    names = []
    for i, joint in enumerate(joints):
        on_joint = [a for a in arm.actuators if a.target == joint
                    and a.trntype == mujoco.mjtTrn.mjTRN_JOINT]
        servo = next((a for a in on_joint if _is_position_servo(a)), None)
        if servo is None:
            for act in on_joint:  # a motor or another actuator the cell's servo replaces
                arm.delete(act)
            servo = arm.add_actuator(name=f"servo_{joint}", target=joint,
                                     trntype=mujoco.mjtTrn.mjTRN_JOINT)
            rng = alone.jnt_range[alone.joint(joint).id]
            if not rng[0] < rng[1]:
                slide = arm.joint(joint).type == mujoco.mjtJoint.mjJNT_SLIDE
                rng = [-1.0, 1.0] if slide else [-2 * np.pi, 2 * np.pi]
            servo.set_to_position(kp=float(kp[i]), kv=float(kv[i]))
            servo.ctrlrange = [float(r) for r in rng]
            servo.forcerange = [-float(limit[i]), float(limit[i])]
        if not servo.name:
            raise ValueError(f"robot.actuators: the position servo on joint {joint!r} needs a "
                             "name")
        names.append(servo.name)
    return tuple(names)


def _make_visual_and_compensated(arm: mujoco.MjSpec) -> None:
    """Every geom of the arm visual (only the head may touch the part, so MJX computes one
    contact), every moving body gravity-compensated (as a torque-controlled arm's controller
    compensates gravity; the servos then hold the posture without sagging)."""
    for geom in arm.geoms:
        geom.contype = 0
        geom.conaffinity = 0
    for body in arm.bodies:
        moving, up = False, body
        while up is not None and up.name != "world":
            moving = moving or len(up.joints) > 0
            up = up.parent
        if moving and body.gravcomp == 0:
            body.gravcomp = 1


def files_of(robot: RobotConfig) -> Tuple[str, ...]:
    """The files a user's arm reads, relative to its MJCF's folder: the MJCF and those of its
    meshes, textures and height fields that lie in or below that folder (for the run
    directory's copy; files named by an absolute path stay where they are)."""
    arm = mujoco.MjSpec.from_file(robot.mjcf)
    folder = os.path.dirname(os.path.abspath(robot.mjcf))
    files = [os.path.basename(robot.mjcf)]
    for items, sub in ((arm.meshes, arm.meshdir), (arm.textures, arm.texturedir),
                       (arm.hfields, "")):
        for item in items:
            if item.file:
                files.append(os.path.normpath(os.path.join(sub or "", item.file)))
    return tuple(f for f in dict.fromkeys(files) if not os.path.isabs(f)
                 and not f.startswith("..") and os.path.isfile(os.path.join(folder, f)))
