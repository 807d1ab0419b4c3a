"""A UR e-Series arm behind the loop's protocol, through ur_rtde (`pip install -e ".[ur]"`).

NOT RUN ON A ROBOT HERE. Its unit tests (tests/test_deploy_ur.py) check the calls it makes
and its frame conversions against values computed by hand, with ur_rtde's two interfaces
replaced by recorders; docs/real-cell.md gives the steps to take on an arm.

The calls (ur_rtde's RTDEControlInterface `c` and RTDEReceiveInterface `r`):
- `zero_sensor`: c.zeroFtSensor();
- `approach`: c.moveL to the start pose backed off `approach_clearance_m` along the tool,
  then c.moveUntilContact with the tool's z at the approach speed (UR's own contact
  detection);
- `command_pose`: c.servoL(pose, 0, 0, control period, lookahead_time, gain);
- `read`: r.getActualTCPForce(), r.getActualTCPPose() and r.getTimestamp();
- `move_to` (the retract): c.servoStop(), then c.moveL to the pose;
- `stop`: c.servoStop(), c.stopScript().

Frames. UR poses are [x, y, z, rx, ry, rz] in the robot's base frame: metres and an
axis-angle rotation vector (radians). `base_in_world` places that base in the loop's world
(the frame the part's path is taught in). The TCP set on the pendant must be the loop's TCP:
at the head's tip, its z along the tool into the work. UR's TCP force is the wrench at the
TCP in base coordinates, the force the surroundings exert on the tool (UR: "forces acting on
the end point of the TCP"), with the installation's payload compensated. The loop reads what
a flange sensor reads (`grind_mjx.deploy.robot`): the force the flange exerts on the tool,
which holds the tool against them. So the backend negates UR's wrench (`force_sign`, -1),
rotates it into the sensor frame, moves its torque from the TCP to the sensor's origin, and
adds back the installation payload's weight (`payload_mass_kg` at `payload_com_sensor_m`),
so that the loop's own compensation (with the fitted tool) is the one that counts. A press
on the part then reads + along the tool's z; `calibrate.py fit` refuses a recording whose
press reads the other way.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np

from grind_mjx import control
from grind_mjx.deploy.robot import Reading
from grind_mjx.deploy.rotations import matrix_from_rotvec, rotvec_from_matrix


class URRobot:
    """A UR e-Series arm as a `Robot`.

    Args:
      rtde_control, rtde_receive: ur_rtde's RTDEControlInterface and RTDEReceiveInterface
        (`connect` opens them).
      control_period_s: the loop's period, servoL's time (s).
      sensor_from_tcp: (3, 3) the sensor frame's rotation in the TCP frame (`Plan`'s).
      sensor_in_tcp_m: (3,) the sensor's origin in the TCP frame (m): for the built-in sensor
        at the flange, minus the pendant's TCP offset.
      base_in_world: (position (3,) m, rotation (3, 3)) of the robot's base in the world;
        default: the world is the base frame.
      payload_mass_kg, payload_com_sensor_m: the installation's payload, whose weight the
        robot subtracts (added back here); 0 kg: nothing to add.
      lookahead_time_s, gain: servoL's smoothing (UR's ranges: 0.03-0.2 s, 100-2000).
      force_sign: -1 (UR's wrench is the surroundings' on the tool); +1 where an arm reports
        the tool's on its surroundings.
      approach_clearance_m: how far above the start the guarded approach begins (m).
      move_speed_m_per_s, move_acceleration_m_per_s2: of moveL.
    """

    def __init__(self, rtde_control, rtde_receive, control_period_s: float,
                 sensor_from_tcp=np.eye(3), sensor_in_tcp_m=(0.0, 0.0, 0.0),
                 base_in_world: Optional[Tuple[Sequence[float], np.ndarray]] = None,
                 payload_mass_kg: float = 0.0, payload_com_sensor_m=(0.0, 0.0, 0.0),
                 lookahead_time_s: float = 0.1, gain: float = 300.0, force_sign: float = -1.0,
                 approach_clearance_m: float = 0.02, move_speed_m_per_s: float = 0.05,
                 move_acceleration_m_per_s2: float = 0.5):
        self.c, self.r = rtde_control, rtde_receive
        self.period = float(control_period_s)
        self.sensor_from_tcp = np.asarray(sensor_from_tcp, np.float64)
        self.sensor_in_tcp = np.asarray(sensor_in_tcp_m, np.float64)
        pos, rot = base_in_world or ((0.0, 0.0, 0.0), np.eye(3))
        self.base_pos, self.base_rot = np.asarray(pos, np.float64), np.asarray(rot, np.float64)
        self.payload_mass = float(payload_mass_kg)
        self.payload_com = np.asarray(payload_com_sensor_m, np.float64)
        self.lookahead, self.gain = float(lookahead_time_s), float(gain)
        if force_sign not in (-1.0, 1.0):
            raise ValueError(f"force_sign must be -1 or +1, got {force_sign!r}")
        self.force_sign = float(force_sign)
        self.clearance = float(approach_clearance_m)
        self.speed, self.accel = float(move_speed_m_per_s), float(move_acceleration_m_per_s2)

    @classmethod
    def connect(cls, host: str, control_period_s: float, **kwargs) -> "URRobot":
        """Opens ur_rtde's interfaces to the arm at `host` (its IP address); ImportError
        without ur_rtde, ConnectionError when no arm answers there."""
        try:
            import rtde_control
            import rtde_receive
        except ImportError as exc:
            raise ImportError("the ur robot needs ur_rtde: pip install -e \".[ur]\"") from exc
        frequency = 1.0 / control_period_s
        try:
            interfaces = (rtde_control.RTDEControlInterface(host, frequency),
                          rtde_receive.RTDEReceiveInterface(host, frequency))
        except RuntimeError as exc:  # ur_rtde's way of saying it found no arm there
            raise ConnectionError(f"--ur-host {host}: {exc}") from exc
        return cls(*interfaces, control_period_s, **kwargs)

    # -- frames -----------------------------------------------------------------------------

    def to_ur_pose(self, pos_m, rot) -> list:
        """A world TCP pose as UR's [x, y, z, rx, ry, rz] in the base frame."""
        p = self.base_rot.T @ (np.asarray(pos_m, np.float64) - self.base_pos)
        return [*map(float, p), *map(float, rotvec_from_matrix(self.base_rot.T @ rot))]

    def from_ur_pose(self, pose) -> Tuple[np.ndarray, np.ndarray]:
        """UR's base-frame pose [x, y, z, rx, ry, rz] as (position (3,), rotation (3, 3)),
        world."""
        pose = np.asarray(pose, np.float64)
        return (self.base_rot @ pose[:3] + self.base_pos,
                self.base_rot @ matrix_from_rotvec(pose[3:]))

    def sensor_wrench(self, tcp_force_base, tcp_rot_base) -> np.ndarray:
        """UR's TCP force [fx, fy, fz, tx, ty, tz] (base coordinates, torque about the TCP,
        payload compensated) as the raw wrench (6,) in the sensor frame about its origin."""
        w = self.force_sign * np.asarray(tcp_force_base, np.float64)
        sensor_rot = tcp_rot_base @ self.sensor_from_tcp
        tcp_from_sensor = -(tcp_rot_base @ self.sensor_in_tcp)  # p_tcp - p_sensor, base
        force = sensor_rot.T @ w[:3]
        torque = sensor_rot.T @ (w[3:] + np.cross(tcp_from_sensor, w[:3]))
        if self.payload_mass:  # the installation payload's weight, which UR took out
            zero = np.zeros(3)  # what compensating a zero reading takes out, back
            weight = -np.concatenate(control.compensate_gravity(
                zero, zero, self.base_rot @ sensor_rot, self.payload_mass, self.payload_com, np))
            force, torque = force + weight[:3], torque + weight[3:]
        return np.concatenate([force, torque])

    # -- the protocol -----------------------------------------------------------------------

    def zero_sensor(self) -> None:
        self.c.zeroFtSensor()

    def approach(self, start_pos_m, start_rot, speed_m_per_s, contact_force_n) -> None:
        axis = np.asarray(start_rot)[:, 2]
        above = np.asarray(start_pos_m, np.float64) - self.clearance * axis
        self.c.moveL(self.to_ur_pose(above, start_rot), self.speed, self.accel)
        down = self.base_rot.T @ axis * float(speed_m_per_s)
        self.c.moveUntilContact([*map(float, down), 0.0, 0.0, 0.0])

    def command_pose(self, pos_m, rot) -> None:
        self.c.servoL(self.to_ur_pose(pos_m, rot), 0.0, 0.0, self.period, self.lookahead,
                      self.gain)

    def read(self) -> Reading:
        force = self.r.getActualTCPForce()
        pose = np.asarray(self.r.getActualTCPPose(), np.float64)
        pos, rot = self.from_ur_pose(pose)
        return Reading(self.sensor_wrench(force, matrix_from_rotvec(pose[3:])), pos, rot,
                       float(self.r.getTimestamp()))

    def move_to(self, pos_m, rot) -> None:
        self.c.servoStop()
        self.c.moveL(self.to_ur_pose(pos_m, rot), self.speed, self.accel)

    def stop(self) -> None:
        self.c.servoStop()
        self.c.stopScript()
