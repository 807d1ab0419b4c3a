"""The robot as the control loop sees it: read the wrench and the pose, command a pose, zero
the sensor, move to a pose, stop. numpy only.

Frames and units, for every backend:
- world: the frame the part and its taught path are given in (m), z up. A backend whose
  controller has its own base frame converts (`grind_mjx.deploy.ur.URRobot`'s `base_in_world`).
- TCP: the tool centre point at the head's tip, its z axis along the tool into the work
  (pointing down for a vertical tool). A pose is its position (3,) and rotation (3, 3) in
  the world; the rotation's columns are the TCP's axes.
- sensor: the F/T sensor's frame at the flange, a fixed rotation `sensor_from_tcp` off the
  TCP's (`Plan.sensor_from_tcp`). A wrench is (fx, fy, fz, tx, ty, tz) in that frame (N,
  N m), the torque about the sensor's origin, *before* gravity compensation: the tool's
  weight included. The loop compensates it (`grind_mjx.control.compensate_gravity`).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np


class Reading(NamedTuple):
    """One reading of the robot, taken together."""

    wrench: np.ndarray
    """(6,) the sensor's raw wrench in the sensor frame (N, N m), the tool's weight included."""
    tcp_pos_m: np.ndarray
    """(3,) the TCP's measured position, world (m)."""
    tcp_rot: np.ndarray
    """(3, 3) the TCP's measured orientation, world."""
    time_s: float = 0.0
    """When it was taken, on the robot's clock (s): what a calibration's drift is fitted
    against."""


class Robot(Protocol):
    """What the control loop (`grind_mjx.deploy.loop.run`) drives.

    The loop calls `approach` once, then per control period `command_pose` and `read`, and
    at the end (or on a stop) `move_to` (the retract) and `stop`. A backend paces nothing
    itself unless it says so: the loop keeps the control period (`run(real_time=True)`).
    """

    def zero_sensor(self) -> None:
        """Tares the sensor in free air: its bias now goes, the tool's weight stays in what
        `read` reports (a backend whose robot tares the weight too adds it back)."""

    def approach(self, start_pos_m: np.ndarray, start_rot: np.ndarray, speed_m_per_s: float,
                 contact_force_n: float) -> None:
        """The guarded approach: moves the TCP to `start_rot` above `start_pos_m` (3,),
        then along the tool's z at `speed_m_per_s` until the force along it passes
        `contact_force_n`, and holds there. Returns when in contact."""

    def command_pose(self, pos_m: np.ndarray, rot: np.ndarray) -> None:
        """Commands the TCP to the pose (position (3,), rotation (3, 3), world) by the end of
        the coming control period (a servo target, not a blocking move)."""

    def read(self) -> Reading:
        """The latest raw wrench and TCP pose."""

    def move_to(self, pos_m: np.ndarray, rot: np.ndarray) -> None:
        """A linear move of the TCP to the pose at the backend's own moderate speed,
        returning when there (blocking): the retract, and the calibration's free-air poses."""

    def stop(self) -> None:
        """Ends the servoing; the robot holds still. Called once, last."""
