"""Grinding to depth's goals (`removal_metrics.depth_goals`) and the lines a run ends with:
the force quality bar for a force run, the depth goals for a run with removal on."""

import pytest

from grind_mjx.evaluation.removal_metrics import (DEPTH_CV_LIMIT, PEAK_LIMIT, depth_goals)
from grind_mjx.training.evaluator import summary_lines


def figures(cv, peak=1.05, start=1.02, end=0.97):
    return {"depth_cv": cv, "peak_ratio": peak, "dwell_start_ratio": start,
            "dwell_end_ratio": end}


def test_cv_goal_is_half_the_best_constant_force_controllers():
    goals = depth_goals({"none": figures(0.9), "pi": figures(0.018),
                         "scheduled_pi": figures(0.0064), "ppo": figures(0.0030)})
    assert goals["depth_cv_limit"] == pytest.approx(0.0032)  # half scheduled_pi's, not none's
    assert goals["cv_met"] and goals["met"]
    missed = depth_goals({"pi": figures(0.0064), "ppo": figures(0.0033)})
    assert not missed["cv_met"] and not missed["met"]
    assert missed["peak_met"] and missed["dwell_met"]


def test_cv_goal_is_at_most_the_absolute_limit():
    goals = depth_goals({"pi": figures(0.14), "ppo": figures(0.031)})
    assert goals["depth_cv_limit"] == DEPTH_CV_LIMIT
    assert not goals["met"]
    assert depth_goals({"pi": figures(0.14), "ppo": figures(0.029)})["met"]


@pytest.mark.parametrize("field,value,goal", [
    ("peak", PEAK_LIMIT + 0.01, "peak_met"), ("start", 1.11, "dwell_met"),
    ("end", 0.89, "dwell_met")])
def test_a_gouge_or_a_dwell_mark_misses(field, value, goal):
    goals = depth_goals({"pi": figures(0.14), "ppo": figures(0.01, **{field: value})})
    assert not goals[goal] and not goals["met"]
    assert goals["cv_met"]


def summary(depth=None):
    errors = {"ppo": {"mean_abs_err_n": 0.123}, "pi": {"mean_abs_err_n": 0.5},
              "none": {"mean_abs_err_n": 2.0}}
    out = {"curved": errors, "quality_bar": {"curved": {"met": True}}}
    if depth is not None:
        out["depth_goals"] = {"curved": depth}
    return out


def test_a_force_run_ends_with_the_quality_bar():
    (line,) = summary_lines(summary())
    assert "ppo 0.123 N" in line and "quality bar met" in line and "depth" not in line


def test_a_removal_run_ends_with_the_depth_goals_not_the_force_bar():
    goals = depth_goals({"pi": figures(0.0064), "ppo": figures(0.0047, peak=1.12)})
    (line,) = summary_lines(summary(goals))
    assert "quality bar" not in line
    assert "ppo depth CV 0.0047 (goal <= 0.0032)" in line
    assert "deepest 1.12 h*" in line and "depth goals NOT met" in line


def test_evaluate_reports_the_depth_goals_under_the_removal_table():
    from grind_mjx.evaluation.report import REMOVAL_COLUMNS, removal_table

    def row(cv, peak):
        full = {k: 1.0 for k, _, _ in REMOVAL_COLUMNS}
        full.update(figures(cv, peak=peak), target_depth_um=3.77)
        return {"removal": full}

    text = removal_table({"pi": row(0.018, 1.5), "compared": row(0.0064, 1.5),
                          "ppo": row(0.0030, 1.1)})
    assert text.endswith("depth CV 0.0030 (goal <= 0.0032), deepest 1.10 h*, dwell marks "
                         "1.02 / 0.97; depth goals met.")
    assert "depth goals" not in removal_table({"pi": row(0.018, 1.5)})
