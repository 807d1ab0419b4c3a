"""The force metrics on traces whose answers are known."""

import numpy as np
import pytest

from grind_mjx.task.metrics import command_rate_metrics, episode_metrics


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


def test_command_rate_counts_the_change_of_dz_after_settling():
    action = np.zeros((2, 100))
    action[0, 25::2] = 0.1  # alternates 0.1, 0 from step 25: |change| 0.1 at every period
    action[1, 10] = 1.0  # a single jump inside the settling time is not counted
    action[1, 60:] = np.nan  # episode 1 ended at step 60
    m = command_rate_metrics(action, dz_max_m=0.0005, control_period_s=0.02)
    # episode 0: 74 changes of 50 um after settling; episode 1: 34 changes of 0 before its end
    assert m["mean_abs_ddz_um"] == pytest.approx(50.0 * 74 / (74 + 34))
    assert m["p99_abs_ddz_um"] == pytest.approx(50.0)
    assert m["rms_action_rate"] == pytest.approx(0.1 * np.sqrt(74 / (74 + 34)))


def test_command_rate_of_episodes_that_all_ended_before_settling_is_nan():
    action = np.full((2, 100), np.nan)
    action[:, :20] = 0.3  # both ended at step 20, inside the 25-period settling time
    m = command_rate_metrics(action, dz_max_m=0.0005, control_period_s=0.02)
    assert set(m) == {"mean_abs_ddz_um", "p99_abs_ddz_um", "rms_action_rate"}
    assert all(np.isnan(v) for v in m.values())
