"""Which checkpoint a run exports (`ppo.export_metric`): by validation reward, or by the
depth uniformity of the validation passes of a run with removal on."""

import csv
import math

import jax
import numpy as np
import pytest
from brax.training.acme import running_statistics

from grind_mjx.training.checkpoints import (DEPTH_CV_METRIC, DEPTH_OFF_TARGET_LIMIT,
                                            DEPTH_OFF_TARGET_METRIC, VALIDATION_METRIC,
                                            RunCheckpoints, validation_metrics)
from grind_mjx.training.evaluator import depth_figures
from grind_mjx.training.progress import Progress


def tiny_params(value: float):
    """brax's (normaliser, policy, value) parameters, small enough to write in milliseconds."""
    norm = running_statistics.init_state(jax.ShapeDtypeStruct((3,), np.float32))
    return (norm, {"params": {"w": np.full((4,), value, np.float32)}}, {"params": {}})


def saved(tmp_path, rows):
    """A run directory's checkpoints: one per (step, metrics)."""
    ckpts = RunCheckpoints(str(tmp_path))
    for step, metrics in rows:
        ckpts.save(step, tiny_params(step), metrics)
    return ckpts


def depth(reward, cv, off_target):
    return {VALIDATION_METRIC: reward, DEPTH_CV_METRIC: cv, DEPTH_OFF_TARGET_METRIC: off_target}


def test_depth_cv_picks_the_most_even_depth_on_target(tmp_path):
    ckpts = saved(tmp_path, [
        (100, depth(-10.0, 0.05, 0.10)),
        (200, depth(-5.0, 0.03, 0.05)),  # the best reward
        (300, depth(-6.0, 0.01, DEPTH_OFF_TARGET_LIMIT + 0.01)),  # even, but off target
        (400, depth(-7.0, 0.02, 0.10)),  # the most even on target
        (500, depth(-8.0, math.nan, 0.0)),  # a pass that left no depth to measure
    ])
    assert ckpts.best_step("episode_reward") == 200
    assert ckpts.best_step("depth_cv") == 400
    np.testing.assert_array_equal(ckpts.load(400)[1]["params"]["w"], np.full(4, 400.0))


def test_depth_cv_falls_back_to_the_reward_without_depth_figures(tmp_path):
    ckpts = saved(tmp_path, [(100, {VALIDATION_METRIC: -3.0}), (200, {VALIDATION_METRIC: -4.0})])
    assert ckpts.best_step("depth_cv") == 100
    off = saved(tmp_path / "off", [(100, depth(-3.0, 0.01, 0.5)), (200, depth(-2.0, 0.02, 0.4))])
    assert off.best_step("depth_cv") == 200  # none on target: the best reward


def test_an_unknown_export_metric_names_the_allowed_ones(tmp_path):
    ckpts = saved(tmp_path, [(100, {VALIDATION_METRIC: -3.0})])
    with pytest.raises(ValueError, match=r"export_metric must be one of \['episode_reward', "
                                         r"'depth_cv'\], got 'depth'"):
        ckpts.best_step("depth")


def removal(cv, mean_um, target_um=10.0):
    return {"depth_cv": cv, "depth_mean_um": mean_um, "target_depth_um": target_um}


def test_depth_figures_weigh_each_part_alike():
    out = depth_figures({"curved": removal(0.01, 11.0), "procedural": removal(0.04, 9.5)})
    assert out["depth_cv"] == pytest.approx(0.02)  # the geometric mean: sqrt(0.01 x 0.04)
    assert out["depth_off_target"] == pytest.approx(0.1)  # the curved part's 11 / 10 - 1
    assert out["procedural/depth_cv"] == 0.04
    assert out["procedural/depth_over_target"] == pytest.approx(0.95)


def test_checkpoints_and_progress_record_the_depth_only_with_removal(tmp_path):
    force = {"episode_reward": -4.0, "mean_abs_err_n": 0.3, "curved/mean_abs_err_n": 0.3}
    with_depth = {**force, **depth_figures({"curved": removal(0.02, 10.5)})}
    assert validation_metrics(force) == {VALIDATION_METRIC: -4.0,
                                         "eval_mean_abs_force_error_n": 0.3}
    assert validation_metrics(with_depth) == {**validation_metrics(force),
                                              DEPTH_CV_METRIC: 0.02,
                                              DEPTH_OFF_TARGET_METRIC: pytest.approx(0.05),
                                              "eval_curved_depth_cv": 0.02}
    lines = []
    progress = Progress(str(tmp_path), 1000, 0, 200, ("curved",), lines.append, removal=True)
    progress.record(0, with_depth, progress.start)
    progress.close()
    with open(progress.csv_path) as f:
        (row,) = list(csv.DictReader(f))
    assert float(row["eval_depth_cv"]) == 0.02 and float(row["eval_curved_depth_cv"]) == 0.02
    assert "depth CV 0.0200" in lines[0]
