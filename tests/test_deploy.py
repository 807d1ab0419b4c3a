"""The deploy loop (grind_mjx.deploy) against the twin: evaluate.py's force trace episode for
episode, every safety stop, the log it leaves, and deploy.py's refusals."""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT, write_policy
from grind_mjx import control, policy_io
from grind_mjx.control import classical, streams
from grind_mjx.deploy import loop, outputs, plan as plans
from grind_mjx.deploy.twin_robot import TwinRobot
from grind_mjx.evaluation import baselines, mcap_log
from grind_mjx.evaluation.policy_config import Scoring, env_config_for
from grind_mjx.task.config import CellConfig
from grind_mjx.task.robot_config import RobotConfig
from grind_mjx.training import presets
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

DELAYED_PREVIEW = CellConfig(observation_mode="history", sensor_delay_range_steps=(2, 2),
                             observe_sensor_delay=True, path_preview_steps=3)
"""A policy that reads a two-period-late sensor, told its delay, and the path three periods
ahead, over a wrench and action history."""


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    root = tmp_path_factory.mktemp("deploy_policies")
    return {"default": write_policy(root / "default", CellConfig(), 0.05, seed=1),
            "delayed_preview": write_policy(root / "delayed", DELAYED_PREVIEW, 0.05, seed=2)}


def deploy_on_twin(policy_path, part, episode=0, seed=0, act=None, robot_wrapper=None,
                   removal=True, clock=None, **plan_changes):
    """(loop Result, TwinRobot, the episode, the cell, the policy) of one deploy pass on
    evaluate.py's episode `episode` of `seed`; in real time on `clock` (a FakeClock) if
    given."""
    policy = policy_io.load(policy_path)
    cfg = env_config_for(policy)
    cfg = dataclasses.replace(cfg, removal=dataclasses.replace(cfg.removal, enabled=removal))
    cell = Cell.build(part, cfg)
    params = streams.episode_set(cell, episode + 1, "evaluation", seed)[episode]
    mass, com = control.tool_estimate(cell.consts, control.as_params(params, np, np.float64))
    plan = plans.plan_for(cfg, cell, part, float(np.ravel(mass)[0]), com,
                          int(params.sensor_delay_steps), float(params.target_force_n),
                          relief=params.relief)
    plan = plan._replace(**plan_changes)
    robot = TwinRobot(cell, params, seed=seed)
    timing = {"real_time": True, "clock": clock, "sleep": clock.sleep} if clock else {}
    result = loop.run(plan, robot_wrapper(robot) if robot_wrapper else robot,
                      act or policy, **timing)
    return result, robot, params, cell, policy


def evaluate_twin_trace(cell, policy, params, seed=0):
    """The first-episode trace evaluate.py records for the policy (`twin_eval._evaluate`)."""
    act = classical.controller_table(cell.cfg, classical.PIGains(), policy, np)["ppo"]
    return Twin(cell, seed=seed).rollout(params, baselines.stateful(act, params))


@pytest.mark.parametrize("name", ["default", "delayed_preview"])
@pytest.mark.parametrize("part", ["planar", "curved"])
def test_the_loop_driving_the_twin_gives_evaluates_force_trace(policies, name, part):
    result, robot, params, cell, policy = deploy_on_twin(policies[name], part, episode=1)
    reference = evaluate_twin_trace(cell, policy, params)
    ours = robot.arrays()
    assert result.stop_reason is None
    assert len(ours["normal_force_n"]) == len(reference["normal_force_n"]) == 200
    assert np.abs(ours["normal_force_n"] - reference["normal_force_n"]).max() < 1e-9
    np.testing.assert_allclose(result.trace["obs"], reference["obs"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(result.trace["action"], reference["action"], atol=1e-9, rtol=0)
    assert np.ptp(reference["normal_force_n"][20:]) > 0.05  # the press moved: a real check
    if name == "delayed_preview":  # the sensor's delay reaches the loop two periods late
        assert int(params.sensor_delay_steps) == 2
        wrench = result.trace["obs"][:, :6]  # the newest reading of the history
        assert np.abs(wrench[:2]).max() < 1e-12 and np.abs(wrench[2]).max() > 1e-4


VARIANTS = {
    "paper": (CellConfig(observation_mode="paper", path_preview_steps=0), "curved"),
    "ur5e": (CellConfig(robot=RobotConfig(builtin="ur5e")), "curved"),
    "feed_ramp_and_drift": (CellConfig(feed_acceleration_m_per_s2=0.05, observe_feed_speed=True,
                                       sensor_drift_range_n_per_s=0.05,
                                       tool_mass_error_range_kg=(-0.01, 0.01)), "ridge"),
    "guarded_approach": (CellConfig(approach_speed_m_per_s=0.01,
                                    initial_offset_centre_m=-0.002), "planar"),
    "removal_preset": (presets.get("removal").configs()[0], "planar"),
}
"""Policies of other inputs, arms and parts: each trace as evaluate.py's to 1e-9 N."""


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_other_policies_and_cells_give_evaluates_force_trace(name, tmp_path):
    cfg, part = VARIANTS[name]
    policy_path = write_policy(tmp_path / name, cfg.validate(), 0.05, seed=3)
    result, robot, params, cell, policy = deploy_on_twin(policy_path, part, episode=2)
    reference = evaluate_twin_trace(cell, policy, params)
    assert len(robot.arrays()["normal_force_n"]) == len(reference["normal_force_n"]) == 200
    assert np.abs(robot.arrays()["normal_force_n"] - reference["normal_force_n"]).max() < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("part", ["planar", "curved"])
def test_the_loop_with_a_trained_policy_gives_evaluates_force_trace(first_run, part):
    policy_path = os.path.join(first_run[0], "policy.npz")
    result, robot, params, cell, policy = deploy_on_twin(policy_path, part)
    reference = evaluate_twin_trace(cell, policy, params)
    assert np.abs(robot.arrays()["normal_force_n"] - reference["normal_force_n"]).max() < 1e-9


def test_the_log_round_trips_and_carries_the_passes_topics(policies, tmp_path):
    result, robot, params, cell, policy = deploy_on_twin(policies["default"], "planar")
    depth = {k: v for k, v in robot.arrays().items() if k.startswith("removal_")}
    outputs.write(str(tmp_path / "run"), *_plan_of(result, cell, policy, params), result,
                  Scoring.of(policy), {}, "planar", depth)
    log = mcap_log.read_log(str(tmp_path / "run" / outputs.LOG_NAME))
    topics = {t.rsplit("/", 1)[1] for t in log}
    assert topics == {"wrench_raw", "wrench", "tcp_pose", "tcp_command", "control", "depth"}
    np.testing.assert_array_equal(log["/planar/deploy/wrench_raw"]["force"],
                                  result.trace["wrench_raw"][:, :3])
    np.testing.assert_array_equal(log["/planar/deploy/tcp_command"]["position"],
                                  result.trace["tcp_cmd_pos_m"])
    np.testing.assert_array_equal(log["/planar/deploy/control"]["action"],
                                  result.trace["action"])
    assert log["/planar/deploy/depth"]["depth_um"].max() > 0


def _plan_of(result, cell, policy, params):
    """The plan deploy_on_twin used (rebuilt: the same inputs)."""
    mass, com = control.tool_estimate(cell.consts, control.as_params(params, np, np.float64))
    return (plans.plan_for(cell.cfg, cell, cell.part_names[0], float(np.ravel(mass)[0]), com,
                           int(params.sensor_delay_steps), float(params.target_force_n),
                           relief=params.relief),)


# ---------------------------------------------------------------------------------------------
# SAFETY STOPS: each within one period, the tool retracted, the log complete


def _pushing(obs):
    return np.array([1.0])  # the largest press, every period


class FakeClock:
    """A clock that only sleeping (and a SlowRobot's commands) moves, so that real time runs
    the same on any host, however busy."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now

    def sleep(self, seconds):
        assert seconds > 0
        self.now += seconds


class SlowRobot:
    """The twin, its commands taking `delay_s` of `clock` (or of the real one) from period
    `start` on."""

    def __init__(self, robot, start, delay_s, clock=None):
        self.robot, self.start, self.delay_s, self.count = robot, start, delay_s, 0
        self.clock = clock

    def __getattr__(self, name):
        return getattr(self.robot, name)

    def command_pose(self, pos, rot):
        if self.count >= self.start:
            self.clock.sleep(self.delay_s) if self.clock else time.sleep(self.delay_s)
        self.count += 1
        self.robot.command_pose(pos, rot)


class InterruptedRobot(SlowRobot):
    """The twin, interrupted by a SIGINT (Ctrl-C) as it reads period `start`."""

    def read(self):
        if len(self.robot.trace.get("normal_force_n", ())) == self.start + 1:
            signal.raise_signal(signal.SIGINT)
        return self.robot.read()


def _check_stop(result, robot, reason, period, tmp_path, cell, params, policy):
    assert result.stop_reason == reason and result.stop_period == period, result.stop_message
    commanded = len(robot.trace["normal_force_n"])
    assert commanded in (period, period + 1)  # no command after the period that stopped it
    assert robot.stopped
    retracted = robot.retract_trace["tcp_pos_m"][-1] - robot.trace["tcp_pos_m"][-1]
    assert retracted[2] > 0.02  # up, by the retract beyond the part's compression
    assert abs(robot.retract_trace["normal_force_n"][-1]) < 0.05  # off the part
    outputs.write(str(tmp_path / reason.replace(" ", "_")), *_plan_of(result, cell, policy,
                                                                        params),
                  result, Scoring.of(policy), {}, "planar")
    log = mcap_log.read_log(str(tmp_path / reason.replace(" ", "_") / outputs.LOG_NAME))
    assert len(log["/planar/deploy/control"]["normal_force_n"]) == len(
        result.trace["normal_force_n"])
    assert log["/planar/deploy/stop"]["message"] == [result.stop_message]


def test_the_force_limit_stops_the_pass_in_the_period_it_is_passed(policies, tmp_path):
    result, robot, params, cell, policy = deploy_on_twin(policies["default"], "planar",
                                                         act=_pushing, removal=False)
    # the same pass with a limit the press passes halfway
    force = np.asarray(result.trace["normal_force_n"])
    limit = float(force[0] + 0.3 * (force.max() - force[0]))
    first = int(np.argmax(np.abs(force) > limit))
    base = _plan_of(result, cell, policy, params)[0]
    safety = dataclasses.replace(base.safety, force_limit_n=limit)
    result, robot, params, cell, policy = deploy_on_twin(
        policies["default"], "planar", act=_pushing, removal=False, safety=safety)
    _check_stop(result, robot, "force limit", first, tmp_path, cell, params, policy)
    assert abs(result.trace["normal_force_n"][-1]) > limit


def test_leaving_the_workspace_box_stops_the_pass(policies, tmp_path):
    result, robot, params, cell, policy = deploy_on_twin(policies["default"], "planar",
                                                         act=_pushing, removal=False)
    base = _plan_of(result, cell, policy, params)[0]
    z = result.trace["tcp_pos_m"][:, 2]
    floor = float(z[0] - 0.5 * (z[0] - z.min()))  # the pushed TCP sinks through it
    first = int(np.argmax(z < floor))
    low = (base.safety.workspace_low_m[0], base.safety.workspace_low_m[1], floor)
    safety = dataclasses.replace(base.safety, workspace_low_m=low)
    # the commanded pose leaves the box first: the loop refuses to send it
    result, robot, params, cell, policy = deploy_on_twin(policies["default"], "planar",
                                                         act=_pushing, removal=False,
                                                         safety=safety)
    assert result.stop_reason == "workspace" and result.stop_period <= first
    assert "not sent" in result.stop_message or "left" in result.stop_message
    _check_stop(result, robot, "workspace", result.stop_period, tmp_path, cell, params, policy)


def test_the_watchdog_stops_after_its_late_periods(policies, tmp_path):
    result, _, params, cell, policy = deploy_on_twin(policies["default"], "planar",
                                                     removal=False)
    safety = dataclasses.replace(_plan_of(result, cell, policy, params)[0].safety,
                                 late_tolerance_s=0.005, max_late_periods=3)
    clock = FakeClock()
    result, robot, params, cell, policy = deploy_on_twin(
        policies["default"], "planar", removal=False, safety=safety, clock=clock,
        robot_wrapper=lambda r: SlowRobot(r, start=10, delay_s=0.008, clock=clock))
    _check_stop(result, robot, "watchdog", 12, tmp_path, cell, params, policy)
    np.testing.assert_allclose(result.trace["lateness_s"][10:13], 0.008, atol=1e-9)
    assert np.all(result.trace["lateness_s"][:10] == 0.0)


def test_off_real_time_late_periods_do_not_stop_the_pass(policies):
    """A simulated pass run as fast as it goes: nothing waits on its commands, so a busy
    host's late periods are recorded and do not stop it."""
    result, robot, params, cell, policy = deploy_on_twin(policies["default"], "planar",
                                                         removal=False)
    safety = dataclasses.replace(_plan_of(result, cell, policy, params)[0].safety,
                                 late_tolerance_s=0.001, max_late_periods=1)
    result, robot, *_ = deploy_on_twin(
        policies["default"], "planar", removal=False, safety=safety,
        robot_wrapper=lambda r: SlowRobot(r, start=10, delay_s=0.002))
    assert result.stop_reason is None and len(result.trace["lateness_s"]) == 200
    assert np.all(result.trace["lateness_s"][10:] > 0.001)


def test_ctrl_c_stops_the_pass_and_retracts(policies, tmp_path):
    # Ctrl-C as an interactive run gets it (a shell starts background jobs ignoring SIGINT)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _ctrl_c(policies, tmp_path)
    finally:
        signal.signal(signal.SIGINT, previous)


def _ctrl_c(policies, tmp_path):
    result, robot, params, cell, policy = deploy_on_twin(
        policies["default"], "planar", removal=False,
        robot_wrapper=lambda r: InterruptedRobot(r, start=30, delay_s=0.0))
    _check_stop(result, robot, "interrupt", 30, tmp_path, cell, params, policy)


# ---------------------------------------------------------------------------------------------
# THE COMMAND LINE AND WHAT THE LOOP IMPORTS


def test_the_loop_imports_neither_jax_nor_mujoco():
    code = ("import sys, grind_mjx.deploy.loop, grind_mjx.deploy.ur, grind_mjx.policy_io; "
            "print([m for m in sys.modules if m.split('.')[0] in ('jax', 'mujoco', 'flax')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.strip()
    assert out == "[]"


def _deploy(args, tmp_path):
    return subprocess.run([sys.executable, os.path.join(ROOT, "deploy.py"), *args],
                          capture_output=True, text=True, cwd=tmp_path)


def test_deploy_py_runs_a_pass_and_writes_its_log(policies, tmp_path):
    out = tmp_path / "run"
    done = _deploy(["--policy", policies["delayed_preview"], "--robot", "twin", "--part",
                    "curved", "--out", str(out)], tmp_path)
    assert done.returncode == 0, done.stderr
    assert "200 periods, the whole pass" in done.stdout
    import json

    report = json.loads((out / outputs.SUMMARY_NAME).read_text())
    assert report["sensor_delay_steps"] == 2 and report["stop_reason"] is None
    assert report["twin_force"]["rmse_n"] > 0


@pytest.mark.parametrize("flags, message", [
    (["--env.control_period_s", "0.01"], "env.control_period_s: the policy was trained with"),
    (["--env.tool_axis", "normal"], "env.tool_axis"),
    (["--env.path_preview_steps", "4"], "env.path_preview_steps"),
    (["--cell", "missing.json"], "--cell missing.json"),
])
def test_deploy_py_refuses_a_robot_that_disagrees_with_the_policy(policies, tmp_path, flags,
                                                                  message):
    out = tmp_path / "run"
    done = _deploy(["--policy", policies["default"], "--robot", "twin", "--out", str(out),
                    *flags], tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not out.exists()


def test_a_cell_file_without_its_fitted_block_is_refused(policies, tmp_path):
    (tmp_path / "cell.json").write_text('{"env": {}}')
    done = _deploy(["--policy", policies["default"], "--robot", "twin", "--cell", "cell.json",
                    "--out", str(tmp_path / "run")], tmp_path)
    assert done.returncode == 2 and "no fitted" in done.stderr
    assert not (tmp_path / "run").exists()


def test_the_twins_sensor_tares_its_bias_away_and_keeps_the_tools_weight():
    cell = Cell.build("planar", CellConfig(sensor_bias_range_n=0.5, sensor_noise_std_n=0.0))
    params = streams.episode_set(cell, 1, "evaluation", 0)[0]
    robot = TwinRobot(cell, params)
    plan = plans.plan_for(cell.cfg, cell, "planar")
    start = loop.start_pose(plan, control.initial_control_state(plan.params, plan.consts,
                                                                plan.cfg, np), None)
    robot.approach(*start, 0.005, 5.0)
    robot.move_to(start[0] - 0.03 * start[1][:, 2], start[1])

    def compensated():
        r = robot.read()
        return control.compensate_gravity(r.wrench[:3], r.wrench[3:], r.tcp_rot, plan.tool_mass_kg,
                                          plan.tool_com_sensor_m, np)[0]

    assert np.abs(params.sensor_bias[:3]).max() > 0.2
    np.testing.assert_allclose(compensated(), params.sensor_bias[:3], atol=0.01)
    robot.zero_sensor()
    np.testing.assert_allclose(compensated(), 0.0, atol=1e-12)
    assert robot.read().wrench[2] < -2.5  # the 0.3 kg tool still hangs from the sensor


def test_real_time_holds_the_control_period(policies):
    """With a clock that only sleeping moves, every command goes out on its period's tick."""
    clock, sent = FakeClock(), []

    class Timed(SlowRobot):
        def command_pose(self, pos, rot):
            sent.append(clock())
            self.robot.command_pose(pos, rot)

    policy = policy_io.load(policies["default"])
    cfg = env_config_for(policy)
    cell = Cell.build("planar", cfg)
    params = streams.episode_set(cell, 1, "evaluation", 0)[0]
    plan = plans.plan_for(cfg, cell, "planar", sensor_delay_steps=0)
    result = loop.run(plan, Timed(TwinRobot(cell, params), 0, 0.0), policy, real_time=True,
                      clock=clock, sleep=clock.sleep)
    ticks = np.diff(sent)
    np.testing.assert_allclose(ticks, cfg.control_period_s, rtol=0, atol=1e-9)
    assert len(sent) == cfg.episode_steps and np.all(result.trace["lateness_s"] == 0.0)


def test_the_loop_gives_the_trace_evaluate_py_logs(policies, tmp_path):
    """evaluate.py --log-mcap's own first episode of the policy on curved (removal on, as
    evaluate.py's default), against deploy's."""
    from grind_mjx.evaluation import twin_eval
    from grind_mjx.evaluation.policy_config import saved_env_config

    saved = saved_env_config(policy_io.load(policies["delayed_preview"]))
    env = dataclasses.replace(saved, removal=dataclasses.replace(saved.removal, enabled=True))
    twin_eval.evaluate(policies["delayed_preview"], str(tmp_path / "eval"), episodes=1,
                       workpieces=["curved"], env_cfg=env, mjx=False, log=lambda *_: None,
                       log_mcap=True)
    logged = mcap_log.read_log(str(tmp_path / "eval" / "episodes.mcap"))
    result, robot, params, cell, policy = deploy_on_twin(policies["delayed_preview"], "curved")
    force = logged["/curved/ppo/control"]["normal_force_n"]
    assert len(force) == 200
    assert np.abs(robot.arrays()["normal_force_n"] - force).max() < 1e-9
