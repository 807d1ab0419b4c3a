"""The ur backend (grind_mjx.deploy.ur) without a robot: ur_rtde's two interfaces replaced by
recorders, its calls and frame conversions checked against values worked out by hand."""

import math
import re

import numpy as np
import pytest

from grind_mjx.control.sensing import GRAVITY_M_PER_S2
from grind_mjx.deploy import loop, plan as plans
from grind_mjx.deploy.rotations import matrix_from_rotvec, rotvec_from_matrix
from grind_mjx.deploy.ur import URRobot
from grind_mjx.twin.cell import Cell

DOWN = np.diag([1.0, -1.0, -1.0])
"""A tool pointing straight down: its z along -world z (a half turn about x)."""
HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0])
"""A base turned a half turn about z in the world, as UR bases often stand to a cell."""


class Recorder:
    """ur_rtde's RTDEControlInterface and RTDEReceiveInterface in one: each call recorded,
    the measured pose the last commanded one, the force `force`."""

    def __init__(self, pose, force):
        self.calls, self.pose, self.force = [], list(pose), list(force)

    def __getattr__(self, name):
        def call(*args):
            self.calls.append((name, args))
            if name in ("servoL", "moveL"):
                self.pose = list(args[0])
            return True

        return call

    def getActualTCPPose(self):
        self.calls.append(("getActualTCPPose", ()))
        return list(self.pose)

    def getActualTCPForce(self):
        self.calls.append(("getActualTCPForce", ()))
        return list(self.force)

    def getTimestamp(self):
        self.calls.append(("getTimestamp", ()))
        return 0.002 * len(self.calls)


def test_rotation_vectors_match_hand_computed_rotations():
    np.testing.assert_allclose(matrix_from_rotvec([0, 0, math.pi / 2]),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(matrix_from_rotvec([math.pi, 0, 0]), DOWN, atol=1e-15)
    np.testing.assert_allclose(rotvec_from_matrix(DOWN), [math.pi, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rotvec_from_matrix(np.eye(3)), [0, 0, 0])
    # a tool down and turned 90 degrees about world z: R = Rz(90) Rx(180)
    rot = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    v = rotvec_from_matrix(rot)  # a half turn about (1, 1, 0) / sqrt 2
    np.testing.assert_allclose(np.abs(v), [math.pi / math.sqrt(2)] * 2 + [0], atol=1e-9)
    np.testing.assert_allclose(matrix_from_rotvec(v), rot, atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.normal(size=3)
        v *= rng.uniform(0, math.pi) / np.linalg.norm(v)
        np.testing.assert_allclose(rotvec_from_matrix(matrix_from_rotvec(v)), v, atol=1e-9)


def test_world_poses_become_base_poses_as_worked_out_by_hand():
    robot = URRobot(Recorder([0] * 6, [0] * 6), None, 0.02,
                    base_in_world=((0.1, 0.0, 0.0), HALF_TURN_Z))
    # world (0.5, 0.2, 0.3) is (0.4, 0.2, 0.3) from the base, which the half turn negates in
    # x and y; the tool down in the world, Rz(180)^T diag(1, -1, -1) = diag(-1, 1, -1), is a
    # half turn about the base's y
    pose = robot.to_ur_pose([0.5, 0.2, 0.3], DOWN)
    np.testing.assert_allclose(pose[:3], [-0.4, -0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(np.abs(pose[3:]), [0, math.pi, 0], atol=1e-12)
    pos, rot = robot.from_ur_pose(pose)
    np.testing.assert_allclose(pos, [0.5, 0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(rot, DOWN, atol=1e-12)


def test_the_tcp_force_becomes_the_sensor_wrench_as_worked_out_by_hand():
    # the sensor 0.1 m up the tool from the TCP; the tool down in the base frame
    robot = URRobot(None, None, 0.02, sensor_in_tcp_m=(0.0, 0.0, -0.1))
    # the part pushes the head up, +z in the base: the flange holds the tool down, +z along
    # the tool (which points down): a press
    np.testing.assert_allclose(robot.sensor_wrench([0, 0, 10.0, 0, 0, 0], DOWN),
                               [0, 0, 10.0, 0, 0, 0], atol=1e-15)
    # 1 N along base x on the tip, 0.1 m below the sensor: the flange holds it with -1 N
    # along x (diag(1, -1, -1) keeps x), and about the sensor with -(r x F), r = (0, 0, -0.1)
    # in the base: -(0, -0.1, 0) = (0, 0.1, 0) in the base, (0, -0.1, 0) in the tool
    np.testing.assert_allclose(robot.sensor_wrench([1.0, 0, 0, 0, 0, 0], DOWN),
                               [-1.0, 0, 0, 0, -0.1, 0], atol=1e-15)
    flipped = URRobot(None, None, 0.02, force_sign=1.0)
    np.testing.assert_allclose(flipped.sensor_wrench([0, 0, 10.0, 0, 0, 0], DOWN),
                               [0, 0, -10.0, 0, 0, 0], atol=1e-15)


def test_the_installation_payload_is_added_back():
    robot = URRobot(None, None, 0.02, payload_mass_kg=0.3,
                    payload_com_sensor_m=(0.0, 0.0, 0.05))
    weight = 0.3 * GRAVITY_M_PER_S2
    # the flange holds the tool up: with the tool down, up is -z along the tool; the centre
    # of mass on the tool's axis makes no torque
    np.testing.assert_allclose(robot.sensor_wrench([0] * 6, DOWN), [0, 0, -weight, 0, 0, 0],
                               atol=1e-12)
    # a horizontal tool, its z along world x and its x along world -z: up is the tool's -x,
    # and about the sensor c x F = (0, 0, 0.05) x (-weight, 0, 0) = (0, -0.05 weight, 0)
    horizontal = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])
    np.testing.assert_allclose(robot.sensor_wrench([0] * 6, horizontal),
                               [-weight, 0, 0, 0, -0.05 * weight, 0], atol=1e-12)


@pytest.fixture(scope="module")
def planar_plan():
    cell = Cell.build("planar")
    return plans.plan_for(cell.cfg, cell, "planar"), cell


def test_a_pass_makes_rtdes_calls_in_order(planar_plan):
    plan, cell = planar_plan
    start_pos, start_rot = loop.start_pose(plan, _state(plan), None)
    rtde = Recorder([*start_pos, *rotvec_from_matrix(start_rot)], [0, 0, 10.0, 0, 0, 0])
    robot = URRobot(rtde, rtde, plan.cfg.control_period_s, sensor_from_tcp=plan.sensor_from_tcp,
                    sensor_in_tcp_m=plans.sensor_in_tcp_m(cell))
    result = loop.run(plan._replace(tare=True), robot, lambda obs: np.array([0.0]))
    names = [name for name, _ in rtde.calls]
    read = ["getActualTCPForce", "getActualTCPPose", "getTimestamp"]
    assert names[:4] == ["servoStop", "moveL", "zeroFtSensor", "moveL"]  # tared in free air
    np.testing.assert_allclose(rtde.calls[1][1][0][:3], start_pos + [0, 0, loop.TARE_LIFT_M],
                               atol=1e-12)
    del rtde.calls[:3]
    names = names[3:]
    assert names[:5] == ["moveL", "moveUntilContact", *read]
    period = names[5:9]
    assert period == ["servoL", *read]
    steps = plan.cfg.episode_steps
    assert names[5:5 + 4 * steps] == period * steps
    assert names[5 + 4 * steps:] == ["servoStop", "moveL", "servoStop", "stopScript"]
    # the approach starts 20 mm up the tool from the start and moves down at its speed
    above = rtde.calls[0][1][0]
    np.testing.assert_allclose(above[:3], start_pos + [0, 0, 0.02], atol=1e-12)
    np.testing.assert_allclose(rtde.calls[1][1][0], [0, 0, -plan.approach_speed_m_per_s,
                                                     0, 0, 0], atol=1e-15)
    # servoL: the commanded pose, over one control period, with the default smoothing
    name, (pose, speed, accel, time_s, lookahead, gain) = rtde.calls[5]
    np.testing.assert_allclose(pose[:3], result.trace["tcp_cmd_pos_m"][0], atol=1e-15)
    assert (time_s, lookahead, gain) == (plan.cfg.control_period_s, 0.1, 300.0)
    # the part pushing 10 N up along the base's z is a 10 N press, less the tool's weight
    # that the installation's payload (0 kg here) left in and the loop takes out
    weight = plan.tool_mass_kg * GRAVITY_M_PER_S2
    assert abs(result.trace["normal_force_n"][0] - (10.0 + weight)) < 1e-9


def _state(plan):
    from grind_mjx import control

    return control.initial_control_state(plan.params, plan.consts, plan.cfg, np)


def _accepts(method, count: int) -> bool:
    """Whether one of a pybind11 method's signatures (its docstring's) takes `count`
    positional arguments after self."""
    for line in (method.__doc__ or "").splitlines():
        m = re.search(r"\w+\(self: [\w.]+(.*)\) ->", line)
        if not m:
            continue
        params = [p for p in re.split(r", (?=\w+: )", m.group(1).lstrip(", ")) if p]
        required = [p for p in params if "=" not in p]
        if len(required) <= count <= len(params):
            return True
    return False


def test_every_call_is_one_ur_rtde_takes(planar_plan):
    rtde_control = pytest.importorskip("rtde_control")
    rtde_receive = pytest.importorskip("rtde_receive")
    plan, cell = planar_plan
    start_pos, start_rot = loop.start_pose(plan, _state(plan), None)
    rtde = Recorder([*start_pos, *rotvec_from_matrix(start_rot)], [0, 0, 10.0, 0, 0, 0])
    robot = URRobot(rtde, rtde, plan.cfg.control_period_s)
    loop.run(plan._replace(tare=True), robot, lambda obs: np.array([0.0]))
    for name, args in {name: args for name, args in rtde.calls}.items():
        owner = (rtde_receive.RTDEReceiveInterface if name.startswith("get")
                 else rtde_control.RTDEControlInterface)
        assert _accepts(getattr(owner, name), len(args)), (name, len(args))



def test_deploy_py_refuses_a_host_with_no_arm(tmp_path):
    pytest.importorskip("rtde_control")
    import os
    import subprocess
    import sys

    from conftest import ROOT, write_policy
    from grind_mjx.task.config import CellConfig

    policy = write_policy(tmp_path / "policy", CellConfig(), 0.05)
    done = subprocess.run([sys.executable, os.path.join(ROOT, "deploy.py"), "--policy", policy,
                           "--robot", "ur", "--ur-host", "127.0.0.1", "--out",
                           str(tmp_path / "run")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "--ur-host 127.0.0.1" in done.stderr, done.stderr
    assert not (tmp_path / "run").exists()
