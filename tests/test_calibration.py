"""calibrate.py: a pass recorded by the loop's robot protocol from the twin, with cell
parameters no other test uses, fitted back within the bars; the recording's files and their
refusals; cell.json's env block as train.py takes it."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, train
from grind_mjx import cli, control
from grind_mjx.calibration import fit, io, ranges, record
from grind_mjx.control import streams
from grind_mjx.deploy import loop, plan as plans
from grind_mjx.deploy.twin_robot import TwinRobot
from grind_mjx.evaluation import mcap_log
from grind_mjx.task.config import CellConfig
from grind_mjx.training import presets
from grind_mjx.twin.cell import Cell

HIDDEN = {
    "soft_late": (dict(stiffness_range_n_per_m=(1730.0, 1730.0),
                       sensor_delay_range_steps=(4, 4), sensor_noise_std_n=0.067,
                       sensor_bias_range_n=0.12, sensor_drift_range_n_per_s=0.003,
                       initial_offset_range_m=0.002), 0.355, 11, "planar"),
    "stiff_prompt": (dict(stiffness_range_n_per_m=(3310.0, 3310.0),
                          sensor_delay_range_steps=(1, 1), sensor_noise_std_n=0.112,
                          sensor_bias_range_n=0.18, initial_offset_range_m=0.002), 0.27, 5,
                     "ridge"),
}
"""The hidden cells: (CellConfig fields, the tool's true mass kg, the episode seed, the part,
whose start on the ridge slopes under the tool)."""


def recorded(name):
    """(the Recording, the twin's episode params, its true tool mass) of a hidden cell."""
    fields, tool_mass_kg, seed, part = HIDDEN[name]
    cell = Cell.build(part, CellConfig(**fields))
    params = streams.episode_set(cell, 1, "evaluation", seed)[0]
    robot = TwinRobot(cell, params, seed=seed, tool_mass_kg=tool_mass_kg)
    return record.record(plans.plan_for(cell.cfg, cell, part), robot, seed), params, \
        tool_mass_kg


@pytest.fixture(scope="module")
def recordings():
    return {name: recorded(name) for name in HIDDEN}


@pytest.mark.parametrize("name", sorted(HIDDEN))
def test_the_fit_finds_the_hidden_cell(recordings, name):
    rec, params, tool_mass_kg = recordings[name]
    fields = HIDDEN[name][0]
    found = fit.fit(rec).values
    stiffness = fields["stiffness_range_n_per_m"][0]
    assert abs(found["stiffness_n_per_m"] / stiffness - 1) < 0.05
    assert found["sensor_delay_steps"] == int(params.sensor_delay_steps)
    assert abs(found["sensor_noise_std_n"] / fields["sensor_noise_std_n"] - 1) < 0.15
    np.testing.assert_allclose(found["sensor_bias_n"][:3], params.sensor_bias[:3], atol=0.02)
    assert abs(found["tool_mass_kg"] / tool_mass_kg - 1) < 0.05
    # the recording has every phase, the free-air holds in five orientations
    assert set(rec.phase) == set(record.PHASES)
    assert np.abs(params.sensor_bias[:3]).max() > 0.03  # a bias worth finding


def test_the_fit_finds_the_drift(recordings):
    rec, params, _ = recordings["soft_late"]
    found = fit.fit(rec)
    drift = np.asarray(found.values["sensor_drift_components_n_per_s"][:3])
    np.testing.assert_allclose(drift, params.sensor_drift[:3],
                               atol=4 * max(found.uncertainty["sensor_drift_n_per_s"], 1e-4))


def test_mcap_and_csv_recordings_round_trip(recordings, tmp_path):
    rec = recordings["soft_late"][0]
    back = io.read(io.write_mcap(str(tmp_path / "pass.mcap"), rec))
    for field in ("time_s", "offset_m", "tcp_pos_m", "wrench", "sensor_from_tcp"):
        np.testing.assert_array_equal(getattr(back, field), getattr(rec, field))
    np.testing.assert_allclose(back.tcp_rot, rec.tcp_rot, atol=1e-15)
    assert back.phase == rec.phase and back.control_period_s == rec.control_period_s
    csv_back = io.read(io.write_csv(str(tmp_path / "pass.csv"), rec), rec.target_force_n)
    np.testing.assert_array_equal(csv_back.wrench, rec.wrench)
    assert fit.fit(csv_back).values["sensor_delay_steps"] == fit.fit(rec).values[
        "sensor_delay_steps"]


def test_a_csv_without_phases_has_them_inferred(recordings, tmp_path):
    rec = recordings["stiff_prompt"][0]
    path = io.write_csv(str(tmp_path / "pass.csv"), rec)
    lines = open(path).read().splitlines()
    with open(path, "w") as f:  # the phase column cut off
        f.write("\n".join(line.rsplit(",", 1)[0] for line in lines) + "\n")
    inferred = io.read(path, rec.target_force_n)
    agree = np.mean(np.array(inferred.phase) == np.array(rec.phase))
    assert agree > 0.95
    found = fit.fit(inferred).values
    assert found["sensor_delay_steps"] == fit.fit(rec).values["sensor_delay_steps"]


def test_the_env_block_is_a_config_train_py_takes(recordings, tmp_path):
    rec = recordings["soft_late"][0]
    document = ranges.cell_document(fit.fit(rec), "pass.mcap")
    path = tmp_path / "cell.json"
    io.write_cell(str(path), document)
    env, ppo = cli.with_config_file(str(path), *presets.get("cpu").configs())
    env.validate()
    assert env.sensor_delay_range_steps == (4, 4)
    low, high = env.stiffness_range_n_per_m
    assert low < 1730.0 < high and env.stiffness_nominal_n_per_m == pytest.approx(1730, rel=0.05)
    assert ppo == presets.get("cpu").configs()[1]
    fitted = json.loads(path.read_text())["fitted"]
    assert set(fitted) >= {"stiffness_n_per_m", "sensor_delay_steps", "sensor_noise_std_n",
                           "sensor_bias_n", "sensor_drift_n_per_s", "tool_mass_kg",
                           "tool_com_m"}
    assert len(fitted["sensor_bias_n"]) == 6 and len(fitted["tool_com_m"]) == 3


def _calibrate(args, cwd):
    return subprocess.run([sys.executable, os.path.join(ROOT, "calibrate.py"), *args],
                          capture_output=True, text=True, cwd=cwd)


def test_calibrate_py_records_and_fits_from_the_command_line(tmp_path):
    fields = ["--env.stiffness_range_n_per_m", "2430", "2430", "--env.sensor_delay_range_steps",
              "2", "2", "--env.sensor_noise_std_n", "0.09", "--env.initial_offset_range_m",
              "0.002", "--twin-tool-mass-kg", "0.32", "--seed", "3"]
    done = _calibrate(["record", "--robot", "twin", "--out", "pass.mcap", *fields], tmp_path)
    assert done.returncode == 0, done.stderr
    done = _calibrate(["fit", "pass.mcap", "--out", "cell.json"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert "sensor_delay_steps: 2" in done.stdout
    fitted = json.loads((tmp_path / "cell.json").read_text())["fitted"]
    assert abs(fitted["stiffness_n_per_m"] / 2430 - 1) < 0.05
    assert abs(fitted["tool_mass_kg"] / 0.32 - 1) < 0.05


def _refused(tmp_path, recording, message):
    done = _calibrate(["fit", recording, "--out", "cell.json"], tmp_path)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not (tmp_path / "cell.json").exists()


def test_a_recording_missing_a_topic_is_refused(recordings, tmp_path):
    rec = recordings["soft_late"][0]
    kept = [m for m in io.messages(rec) if not m[0].endswith("/step")]
    mcap_log.write_messages(str(tmp_path / "pass.mcap"), kept, io.metadata(rec))
    _refused(tmp_path, "pass.mcap", "missing topics ['/calibration/step']")


def test_a_csv_missing_a_column_is_refused(recordings, tmp_path):
    path = io.write_csv(str(tmp_path / "pass.csv"), recordings["soft_late"][0])
    text = open(path).read().replace("fz_n", "force_z")
    open(path, "w").write(text)
    _refused(tmp_path, "pass.csv", "missing columns ['fz_n']")


def test_a_recording_too_short_to_fit_from_is_refused(recordings, tmp_path):
    rec = recordings["soft_late"][0]
    short = rec._replace(**{k: getattr(rec, k)[:300] for k in (
        "time_s", "phase", "offset_m", "tcp_pos_m", "tcp_rot", "wrench")})
    io.write_mcap(str(tmp_path / "short.mcap"), short)
    _refused(tmp_path, "short.mcap", "too short to fit from")


def test_a_recording_whose_press_reads_backwards_is_refused(recordings, tmp_path):
    rec = recordings["soft_late"][0]
    io.write_mcap(str(tmp_path / "flipped.mcap"), rec._replace(wrench=-rec.wrench))
    _refused(tmp_path, "flipped.mcap", "sign is reversed")


def test_the_twin_carries_the_tool_mass_it_is_given():
    cell = Cell.build("planar")
    params = streams.episode_set(cell, 1, "evaluation", 0)[0]
    light, heavy = (TwinRobot(cell, params, tool_mass_kg=m) for m in (0.3, 0.45))
    plan = plans.plan_for(cell.cfg, cell, "planar")
    for robot in (light, heavy):
        start = loop.start_pose(plan, control.initial_control_state(
            plan.params, plan.consts, plan.cfg, np), None)
        robot.approach(*start, 0.005, 5.0)
        robot.move_to(robot.read().tcp_pos_m + [0, 0, 0.05], robot.read().tcp_rot)
    weights = [float(r.arrays(r.retract_trace)["wrench_raw"][-1][2]) for r in (light, heavy)]
    assert weights[1] - weights[0] == pytest.approx(-0.15 * 9.81, rel=0.02)


@pytest.mark.slow
def test_the_fitted_cell_trains_with_train_py(recordings, tmp_path, cache):
    rec = recordings["stiff_prompt"][0]
    io.write_cell(str(tmp_path / "cell.json"), ranges.cell_document(fit.fit(rec), "pass.mcap"))
    done = train(["--preset", "smoke", "--config", str(tmp_path / "cell.json"), "--run-dir",
                  str(tmp_path / "run"), "--no-plots", "--ppo.num_timesteps", "5120",
                  "--ppo.num_evals", "1", "--ppo.workpieces", "planar"], cache=cache)
    assert done.returncode == 0, done.stdout + done.stderr
    env = json.loads((tmp_path / "run" / "config.json").read_text())["config"]["env"]
    assert env["sensor_delay_range_steps"] == [1, 1]
    assert env["stiffness_range_n_per_m"][0] < 3310 < env["stiffness_range_n_per_m"][1]
    assert (tmp_path / "run" / "policy.npz").exists()


def test_train_py_refuses_a_config_file_with_a_bad_field(tmp_path):
    (tmp_path / "cell.json").write_text('{"env": {"stiffness_nominal_n_per_n": 2000}}')
    done = subprocess.run([sys.executable, os.path.join(ROOT, "train.py"), "--config",
                           "cell.json", "--run-dir", "run"], capture_output=True, text=True,
                          cwd=tmp_path)
    assert done.returncode == 2 and "--config cell.json" in done.stderr
    assert "stiffness_nominal_n_per_n" in done.stderr and not (tmp_path / "run").exists()

