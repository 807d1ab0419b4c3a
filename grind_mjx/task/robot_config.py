"""Configuration of the arm that carries the sensor and head (`CellConfig.robot`).

A robot is a built-in arm (`BUILTIN_ARMS`) or a user's MJCF file with the few facts the cell
needs: the flange, the arm's joints, a home posture and its actuators. The cell attaches the
F/T sensor, spindle and head at the flange (`grind_mjx.twin.scene`) and reads everything else
from the compiled model. docs/robots.md is the user's guide.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import NamedTuple, Tuple

from grind_mjx.task.constants import ASSETS_DIR
from grind_mjx.task.validation import finite, one_of, pair_range, positive


class BuiltinArm(NamedTuple):
    """A built-in arm's file (in assets/) and the facts the cell needs of it."""

    mjcf: str
    flange: str
    home_qpos_rad: Tuple[float, ...]


BUILTIN_ARMS = {
    "panda": BuiltinArm("panda_arm.xml", "flange", (0.0, 0.1, 0.0, -2.3, 0.0, 2.4, math.pi / 4)),
    "ur5e": BuiltinArm("ur5e_arm.xml", "flange", (0.0, -1.9, 2.0, -1.67, -math.pi / 2, 0.0)),
}
"""The arms shipped in assets/: a Panda-like 7-joint arm and a UR5e-class 6-joint arm."""


@dataclasses.dataclass(frozen=True)
class RobotConfig:
    """The arm: a built-in one, or a user's MJCF file (docs/robots.md)."""

    builtin: str = "panda"
    """A built-in arm (`BUILTIN_ARMS`): "panda" (Panda-like, 7 joints) or "ur5e" (UR5e-class,
    6 joints). Used when `mjcf` is empty."""
    mjcf: str = ""
    """A user's arm: the path of an MJCF file holding the arm alone (no sensor, tool or
    workpiece). Its options, lights and keyframes are left out; its geoms are made visual
    (only the head touches the part) and its moving bodies gravity-compensated."""
    flange: str = ""
    """The body, site or frame of the user's arm that the F/T sensor is mounted on; its z axis
    points out of the flange. "" for a built-in arm (required with `mjcf`)."""
    joints: Tuple[str, ...] = ()
    """The arm's joints, base to flange (hinge or slide); () = every joint on the chain from
    the world to the flange."""
    home_qpos_rad: Tuple[float, ...] = ()
    """A posture near the work (one value per joint; rad, or m for a slide) from which the
    start postures are solved by IK; () = the built-in's, or the file's keyframe "home", or
    the model's qpos0."""
    actuators: Tuple[str, ...] = ()
    """The arm's position servos, one per joint in the order of `joints`; () = the position
    actuator on each joint, or, for a joint with none or with a motor, a servo the cell adds
    with `servo_kp_n_m_per_rad` and `servo_kv_n_m_s_per_rad` (the motor is removed)."""
    servo_kp_n_m_per_rad: Tuple[float, ...] = (5000.0,)
    """Stiffness of the servos the cell adds (N m/rad, N/m for a slide): one value for every
    joint, or one per joint."""
    servo_kv_n_m_s_per_rad: Tuple[float, ...] = (150.0,)
    """Damping of the servos the cell adds (N m s/rad): one value, or one per joint."""
    servo_torque_limit_n_m: Tuple[float, ...] = (150.0,)
    """Torque limit of the servos the cell adds (N m): one value, or one per joint."""
    base_pos_m: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The arm's base in the world (m). The parts sit around (0.5, 0, 0.15) m: place the base
    so that the taught paths are in reach with the tool pointing down."""
    servo_gain_scale_range: Tuple[float, float] = (1.0, 1.0)
    """Per-episode factor on the stiffness kp and damping kv of every arm servo, log-uniform
    over this range (arm randomisation): the arm's TCP stiffness scales with it. (1, 1): the
    arm as built. Evaluation episodes always use the arm as built."""
    joint_damping_scale_range: Tuple[float, float] = (1.0, 1.0)
    """Per-episode factor on the damping of every arm joint, log-uniform over this range."""
    tool_yaw_deg: float = -45.0
    """The tool's commanded yaw about the vertical (degrees; the tool's x axis from world x),
    held with the tool pointing down. -45: the Panda-like arm's home."""

    @property
    def is_builtin(self) -> bool:
        return not self.mjcf

    @property
    def randomised(self) -> bool:
        """Whether episodes draw the arm's servo gains or joint damping."""
        return (tuple(self.servo_gain_scale_range) != (1.0, 1.0)
                or tuple(self.joint_damping_scale_range) != (1.0, 1.0))

    @property
    def mjcf_path(self) -> str:
        """The arm's MJCF file: the user's, or the built-in's in assets/."""
        return self.mjcf or os.path.join(ASSETS_DIR, BUILTIN_ARMS[self.builtin].mjcf)

    @property
    def flange_name(self) -> str:
        return self.flange or BUILTIN_ARMS[self.builtin].flange

    def validate(self) -> "RobotConfig":
        """Checks the fields that need no file; raises ValueError naming the field
        (`robot.<name>`) and what it allows. The file's facts (flange, joints, actuators,
        reach) are checked when the cell is built (`grind_mjx.twin.scene`)."""
        if self.is_builtin:
            one_of("robot.builtin", self.builtin, tuple(BUILTIN_ARMS))
            for name in ("flange", "joints", "actuators"):
                if getattr(self, name):
                    raise ValueError(f"robot.{name} is for a user's arm (robot.mjcf); the "
                                     f"built-in arm {self.builtin!r} names its own")
        elif self.builtin != RobotConfig.builtin:
            raise ValueError(f"robot.builtin ({self.builtin!r}) and robot.mjcf "
                             f"({self.mjcf!r}) name two arms; set one of them")
        elif not os.path.isfile(self.mjcf):
            raise ValueError(f"robot.mjcf must name an MJCF file, got {self.mjcf!r} "
                             "(no such file)")
        elif not self.flange:
            raise ValueError("robot.flange must name the body or site of robot.mjcf that the "
                             "F/T sensor is mounted on")
        for name in ("joints", "actuators"):
            for i, value in enumerate(getattr(self, name)):
                if not isinstance(value, str) or not value:
                    raise ValueError(f"robot.{name}[{i}] must be a name in robot.mjcf, got "
                                     f"{value!r}")
        for name in ("servo_kp_n_m_per_rad", "servo_kv_n_m_s_per_rad", "servo_torque_limit_n_m"):
            values = getattr(self, name)
            if not values:
                raise ValueError(f"robot.{name} needs one value, or one per joint")
            for i, value in enumerate(values):
                positive(f"robot.{name}[{i}]", value)
        for i, value in enumerate(self.home_qpos_rad):
            finite(f"robot.home_qpos_rad[{i}]", value)
        if len(self.base_pos_m) != 3:
            raise ValueError(f"robot.base_pos_m must be (x, y, z) in m, got {self.base_pos_m!r}")
        for i, value in enumerate(self.base_pos_m):
            finite(f"robot.base_pos_m[{i}]", value)
        finite("robot.tool_yaw_deg", self.tool_yaw_deg)
        for name in ("servo_gain_scale_range", "joint_damping_scale_range"):
            pair_range(f"robot.{name}", getattr(self, name), positive_bounds=True)
        return self
