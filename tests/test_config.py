"""Bad input gets a clear ValueError naming the field, before anything compiles."""

import numpy as np
import pytest

from grind_mjx.twin.cell import Cell
from grind_mjx.task.config import CellConfig, HeightmapConfig
from grind_mjx.task.overrides import with_overrides


@pytest.mark.parametrize("overrides, field", [
    ({"stiffness_range_n_per_m": (0.0, 10.0)}, "stiffness_range_n_per_m"),
    ({"stiffness_range_n_per_m": (-5.0, 10.0)}, "stiffness_range_n_per_m"),
    ({"stiffness_nominal_n_per_m": -1.0}, "stiffness_nominal_n_per_m"),
    ({"target_force_n": 0.0}, "target_force_n"),
    ({"target_force_n": float("nan")}, "target_force_n"),
    ({"feed_speed_m_per_s": float("inf")}, "feed_speed_m_per_s"),
    ({"target_force_range_n": (12.0, 8.0)}, "target_force_range_n"),
    ({"observation_mode": "pixels"}, "observation_mode"),
    ({"control_period_s": 0.021}, "control_period_s"),
    ({"safety_force_n": 5.0}, "safety_force_n"),
    ({"episode_steps": 0}, "episode_steps"),
    ({"solver_iterations": 0}, "solver_iterations"),
    ({"solver_iterations": 2.5}, "solver_iterations"),
    ({"initial_offset_centre_m": 0.2}, "initial_offset_centre_m"),
    ({"initial_offset_centre_m": float("nan")}, "initial_offset_centre_m"),
])
def test_invalid_field_is_named(overrides, field):
    with pytest.raises(ValueError, match=field):
        with_overrides(CellConfig(), overrides).validate()


def test_solver_iterations_reach_the_model_of_both_engines():
    """One model serves MJX (mjx.put_model) and the twin, so both get the iterations."""
    from mujoco import mjx

    from grind_mjx.twin.twin import Twin

    assert Cell.build("planar").model.opt.iterations == 3
    cell = Cell.build("planar", solver_iterations=1)
    assert Twin(cell).model.opt.iterations == 1
    assert mjx.put_model(cell.model, impl="jax").opt.iterations == 1


def test_unknown_field_lists_known_ones():
    with pytest.raises(ValueError, match="unknown config field 'stifness'"):
        with_overrides(CellConfig(), {"stifness": 3.0})


def test_command_line_values_are_parsed_to_field_types():
    from grind_mjx import cli

    args = cli.parse(cli.TrainArgs, ["--env.target_force_n", "12", "--env.stiffness-range-n-per-m",
                                     "500", "9000", "--env.episode_steps", "50",
                                     "--ppo.workpieces", "curved", "--env.heightmap.waypoints_xy_m",
                                     "-0.05", "0", "0.05", "0"], description="")
    assert args.env.target_force_n == 12.0 and args.env.stiffness_range_n_per_m == (500, 9000)
    assert args.env.episode_steps == 50 and args.ppo.workpieces == ("curved",)
    assert args.env.heightmap.waypoints_xy_m == ((-0.05, 0.0), (0.05, 0.0))
    assert cli.given_fields(["--env.target_force_n", "12", "--ppo.num-envs=64", "--run-dir", "x"]
                            ) == ["env.target_force_n", "ppo.num_envs"]


@pytest.mark.parametrize("argv, field", [(["--env.episode_steps", "2.5"], "--env.episode_steps"),
                                         (["--ppo.nonsense", "1"], "--ppo.nonsense")])
def test_bad_command_line_values_exit_2_naming_the_field(capsys, argv, field):
    from grind_mjx import cli

    with pytest.raises(SystemExit) as exc:
        cli.parse(cli.TrainArgs, argv, description="")
    assert exc.value.code == 2 and field in capsys.readouterr().err


def test_python_overrides_are_type_checked():
    cfg = with_overrides(CellConfig(), {"target_force_n": 12,
                                        "stiffness_range_n_per_m": [500, 9000]})
    assert cfg.target_force_n == 12.0 and cfg.stiffness_range_n_per_m == (500, 9000)
    with pytest.raises(ValueError, match="episode_steps must be an integer"):
        with_overrides(CellConfig(), {"episode_steps": 2.5})


def test_an_unknown_part_is_named_with_the_parts_there_are():
    with pytest.raises(ValueError, match=r"workpiece must be one of \['planar', 'curved'"):
        CellConfig().validate(parts=("planar", "teapot"))
    with pytest.raises(ValueError, match="workpiece must be one of"):
        Cell.build("teapot")


def test_defaults_are_never_mutated():
    before = CellConfig()
    Cell.build("curved", target_force_n=15.0)
    assert CellConfig() == before


def _heightmap_cfg(tmp_path, array, waypoints=((-0.03, 0.0), (0.03, 0.0))):
    path = tmp_path / "part.npy"
    np.save(path, array)
    return HeightmapConfig(path=str(path), waypoints_xy_m=waypoints)


def test_heightmap_wrong_shape(tmp_path):
    hm = _heightmap_cfg(tmp_path, np.zeros(10))
    with pytest.raises(ValueError, match="heightmap.path.*2-D"):
        Cell.build("heightmap", heightmap=hm)


def test_heightmap_with_nan(tmp_path):
    arr = np.zeros((20, 20))
    arr[3, 4] = np.nan
    with pytest.raises(ValueError, match="heightmap.path.*non-finite"):
        Cell.build("heightmap", heightmap=_heightmap_cfg(tmp_path, arr))


def test_heightmap_waypoint_off_surface(tmp_path):
    hm = _heightmap_cfg(tmp_path, np.zeros((20, 20)), waypoints=((-0.03, 0.0), (0.2, 0.0)))
    with pytest.raises(ValueError, match=r"waypoints_xy_m\[1\].*off the surface"):
        Cell.build("heightmap", heightmap=hm)


def test_heightmap_missing_file():
    with pytest.raises(ValueError, match="heightmap.path: no such file"):
        Cell.build("heightmap", heightmap=HeightmapConfig(path="/nonexistent/part.npy",
                                                          waypoints_xy_m=((0, 0), (0.01, 0))))


@pytest.mark.parametrize("weights", [(1.0,), (1.0, -1.0), (0.0, 0.0), (1.0, float("nan"))])
def test_part_weights_must_match_the_workpieces(weights):
    from grind_mjx.training.run_config import PPOConfig

    with pytest.raises(ValueError, match="ppo.part_weights must be 2 finite numbers >= 0"):
        PPOConfig(workpieces=("planar", "curved"), part_weights=weights).validate()


def test_path_too_short_for_episode():
    with pytest.raises(ValueError, match="feed_speed_m_per_s"):
        Cell.build("planar", feed_speed_m_per_s=0.5)


def test_help_lists_every_field_with_default_and_meaning():
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, os.path.join(root, "train.py"), "--help"],
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": root},
                         timeout=120)
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.replace("\u2502", " ").split())  # tyro draws boxes of "│"
    assert "--env.target_force_n" in text and "Target normal force (N). (default: 10.0)" in text
    assert "--ppo.num_envs" in text and "(default: 64)" in text
    assert all(f"{name}:" in text for name in ("cpu", "gpu", "smoke"))  # the presets
    assert "import jax" not in out.stderr


def test_a_config_saved_before_the_path_preview_reads_no_preview():
    """policy.json and config.json store every field; one written before a field existed
    lacks it, and is read as that version behaved, not as today's default does."""
    from grind_mjx.task.overrides import from_jsonable, to_jsonable

    saved = to_jsonable(CellConfig(history_length=4, path_preview_steps=0))
    assert from_jsonable(CellConfig, saved) == CellConfig(history_length=4, path_preview_steps=0)
    del saved["path_preview_steps"]
    older = from_jsonable(CellConfig, saved)
    assert older.path_preview_steps == 0 != CellConfig().path_preview_steps
    assert older.observation_size == 7 * 4
    assert from_jsonable(CellConfig, to_jsonable(CellConfig())) == CellConfig()
