"""The force metrics on traces whose answers are known."""

import numpy as np
import pytest

from grind_mjx.metrics import episode_metrics


def test_known_trace():
    force = np.full((2, 100), 10.0)
    force[0, 50:] = 10.5  # 0.5 N error for the last half of episode 0
    m = episode_metrics(force, 10.0, control_period_s=0.02, settle_s=0.0)
    assert m["mean_abs_err_n"] == pytest.approx(0.125)
    assert m["max_abs_err_n"] == pytest.approx(0.5)
    assert m["within_band_frac"] == pytest.approx(0.75)
    assert m["time_to_band_s"] == pytest.approx(0.02)
    assert m["terminated_frac"] == 0.0


def test_settling_is_excluded_and_termination_counts_as_failure():
    force = np.full((1, 100), 10.0)
    force[0, :25] = 40.0  # large error only in the first 0.5 s
    assert episode_metrics(force, 10.0, 0.02)["mean_abs_err_n"] == pytest.approx(0.0)
    force[0, 60:] = np.nan  # the episode hit the safety limit at step 60
    m = episode_metrics(force, 10.0, 0.02)
    assert m["terminated_frac"] == 1.0 and m["contact_loss_frac"] == pytest.approx(40 / 75)
    assert m["mean_abs_err_n"] == pytest.approx(10.0 * 40 / 75)
