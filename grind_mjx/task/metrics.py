"""Force-tracking metrics of episodes (numpy only; shared by training, evaluation and tests)."""

from __future__ import annotations

from typing import Dict

import numpy as np

METRIC_KEYS = ("mean_abs_err_n", "rmse_n", "max_abs_err_n", "within_band_frac",
               "time_to_band_s", "contact_loss_frac", "peak_force_n", "terminated_frac")
"""What `episode_metrics` returns."""

COMMAND_RATE_KEYS = ("mean_abs_ddz_um", "p99_abs_ddz_um", "rms_action_rate")
"""What `command_rate_metrics` returns."""


def after_termination(done) -> np.ndarray:
    """(..., T) bool: True at the steps after each episode's terminating step.

    `done` (..., T) is 1 at the step an episode ended (MJX rollouts run on past it)."""
    done = np.asarray(done)
    return np.cumsum(done, axis=-1) - done > 0


def mask_after_termination(values, done, fill: float = np.nan) -> np.ndarray:
    """(..., T) `values` with the steps after each episode's termination set to `fill`
    (NaN for forces, which `episode_metrics` then counts as 0 N; 0 for rewards)."""
    return np.where(after_termination(done), fill, np.asarray(values))


def episode_metrics(normal_force_n: np.ndarray, target_force_n: np.ndarray, control_period_s: float,
                    settle_s: float = 0.5, band_n: float = 0.2,
                    contact_threshold_n: float = 0.5) -> Dict[str, float]:
    """Metrics over a batch of episodes, pooled.

    Args:
      normal_force_n: (E, T) normal force per control step (N). NaN marks the steps after an
        episode ended at the safety limit: they count as force 0 (the robot has retracted),
        i.e. out of contact, out of band, with the whole target as error.
      target_force_n: (E,) or scalar target (N).
      settle_s: the first `settle_s` of each episode is excluded from the error metrics (s).
      band_n: half width of the tolerance band (N).
    Returns:
      mean_abs_err_n, rmse_n, max_abs_err_n, within_band_frac (after settling);
      time_to_band_s (mean over episodes of the first time |error| <= band; episodes that
      never enter count as the episode length); contact_loss_frac (after settling, force
      below `contact_threshold_n`); peak_force_n (the largest force, settling included);
      terminated_frac (episodes that hit the safety limit).
    """
    raw = np.atleast_2d(np.asarray(normal_force_n, dtype=np.float64))
    terminated = np.isnan(raw).any(axis=1)
    force = np.nan_to_num(raw, nan=0.0)
    target = np.broadcast_to(np.asarray(target_force_n, dtype=np.float64).reshape(-1, 1)
                             if np.ndim(target_force_n) else target_force_n, force.shape)
    settle = int(round(settle_s / control_period_s))
    err = np.abs(force - target)
    err_settled = err[:, settle:]
    first = np.where(err <= band_n, np.arange(force.shape[1]), force.shape[1])
    return {
        "mean_abs_err_n": float(err_settled.mean()),
        "rmse_n": float(np.sqrt(np.mean(err_settled ** 2))),
        "max_abs_err_n": float(err_settled.max()),
        "within_band_frac": float(np.mean(err_settled <= band_n)),
        "time_to_band_s": float(((first.min(axis=1) + 1) * control_period_s).mean()),
        "contact_loss_frac": float(np.mean(force[:, settle:] < contact_threshold_n)),
        "peak_force_n": float(np.max(np.nan_to_num(raw, nan=-np.inf))),
        "terminated_frac": float(terminated.mean()),
    }


def command_rate_metrics(action: np.ndarray, dz_max_m: float, control_period_s: float,
                         settle_s: float = 0.5) -> Dict[str, float]:
    """How jerky a controller's press is: the change of dz between control periods.

    A real arm's controller limits how fast its commanded motion may change (a Franka stops on
    a discontinuous command), so a force controller is judged by this as well as by its error.

    Args:
      action: (E, T) actions in [-1, 1] (dz = action x dz_max_m); NaN after an episode ended.
      settle_s: the first `settle_s` of each episode is excluded, as in `episode_metrics` (s).
    Returns:
      mean_abs_ddz_um: mean |dz_t - dz_(t-1)| after settling (micrometres per period);
      p99_abs_ddz_um: its 99th percentile; rms_action_rate: sqrt(mean (a_t - a_(t-1))^2),
      the action-rate reward term's root mean square (action units).
    """
    a = np.atleast_2d(np.asarray(action, dtype=np.float64))
    change = np.diff(a, axis=1)[:, int(round(settle_s / control_period_s)):]
    change = change[np.isfinite(change)]
    if change.size == 0:  # every episode ended before settling: no press to judge
        return dict.fromkeys(COMMAND_RATE_KEYS, float("nan"))
    ddz_um = np.abs(change) * dz_max_m * 1e6
    return {"mean_abs_ddz_um": float(ddz_um.mean()),
            "p99_abs_ddz_um": float(np.percentile(ddz_um, 99)),
            "rms_action_rate": float(np.sqrt(np.mean(change ** 2)))}
