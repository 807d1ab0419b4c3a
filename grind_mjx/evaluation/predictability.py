"""How far ahead the force a part puts on the head can be predicted: a reference for the
sweep's bars, not a controller (numpy only; docs/results.md, "What the sensor allows").

Every controller here acts on a reading `d` control periods old, and its dz acts one period
on, so it must know the part's push h = d + 1 periods ahead. This bench asks how well the best
*linear* predictor can do that on the sweep's own episodes (the "sweep" stream, 32 per point):

  disturbance D(t) = k_eff x (z of the undeformed surface under the head - z of the taught
  path) at control period t, k_eff = the part in series with the arm's own compliance
  (`CellConstants.arm_tcp_stiffness_n_per_m`): the force the part would add if the head followed the taught
  path, which a controller that knows k_eff and its own presses can read off the sensor.
  The predictor: least squares of D(t + 1), the push where the dz chosen at period t acts,
  on the last H readings of D (the newest from period t - d, with the sensor's noise), the
  taught path's z from the oldest of them to period t + 1 (the robot knows its path), and a
  constant; fitted on "tuning" episodes of the same point, judged on the sweep's. Its error
  plus each episode's true sensor bias and drift (which a controller that trusts the reading
  cannot see) is reported as mean |F - F_target| after the 0.5 s settling time, as the sweep
  reports it.

It is optimistic for a linear controller: quasi-static contact (no mount or arm dynamics),
k_eff and the delay known, one predictor per family, stiffness and delay. It is not a bound
(a nonlinear controller may predict better), but where it is far below a policy's error the
policy has room to improve, and where it is near a bar a linear controller will not beat
the bar by much.
"""

from __future__ import annotations

import inspect

import numpy as np

from grind_mjx import control
from grind_mjx.control import streams
from grind_mjx.evaluation import twin_eval
from grind_mjx.task import metrics
from grind_mjx.twin.cell import Cell

TUNING_EPISODES = 64
"""Episodes per point the predictor is fitted on (the "tuning" stream, never evaluated)."""


def disturbance(cell: Cell, params):
    """(D, path_z, bias) per episode and control period, (E, T + 1) each, N: the part's push
    D(t) (module docstring), k_eff x the taught path's z, and the sensor's true normal bias
    with its drift at each period."""
    cfg = cell.cfg
    periods = np.arange(cfg.episode_steps + 1)
    push, path_z, bias = [], [], []
    for p in params:
        p = control.as_params(p, np, np.float64)
        k = float(p.stiffness_n_per_m)
        arm_k = cell.consts.arm_tcp_stiffness_n_per_m
        k_eff = k * arm_k / (k + arm_k)
        path = control.episode_path(cell.consts, p, np)
        arcs = control.path_arc_m(path.start_arc_m, periods, cfg, np)
        # every period at once: path_point broadcasts over a leading axis of the path
        waypoints = np.broadcast_to(path.waypoints_m, arcs.shape + path.waypoints_m.shape)
        cum_arc = np.broadcast_to(path.cum_arc_m, arcs.shape + path.cum_arc_m.shape)
        points = control.path_point(waypoints, cum_arc, arcs, np)
        surface = control.touch_tcp_z(cell.consts, p, points[:, 0], points[:, 1], np)
        push.append(k_eff * (surface - points[:, 2]))
        path_z.append(k_eff * points[:, 2])
        bias.append(p.sensor_bias[2] + p.sensor_drift[2] * periods * cfg.control_period_s)
    return np.array(push), np.array(path_z), np.array(bias)


def features(push, path_z, delay: int, history: int, first: int, noise_n: float, rng):
    """(X, y, periods) of the least squares: for every episode and every period t from `first`
    at which a dz is chosen, the last `history` noisy readings of the push as a controller
    `delay` periods late sees them (the newest is period t - delay's), the path's z from the
    oldest of them to period t + 1 (relative to the newest reading's), a constant; y = the
    push at period t + 1, where that dz has acted: delay + 1 periods after the newest reading.
    Rows are period-major; `periods` is t + 1 for each row."""
    seen = push + rng.normal(0.0, noise_n, push.shape)
    rows, targets, periods = [], [], []
    for t in range(first, push.shape[1] - 1):
        newest = t - delay
        lags = [seen[:, max(newest - j, 0)] for j in range(history)]
        path = [path_z[:, max(j, 0)] - path_z[:, max(newest, 0)]
                for j in range(newest - history, t + 2)]
        rows.append(np.stack(lags + path + [np.ones(len(push))], axis=1))
        targets.append(push[:, t + 1])
        periods.append(np.full(len(push), t + 1))
    return np.concatenate(rows), np.concatenate(targets), np.concatenate(periods)


def prediction_miss(fit, judged, delay: int, history: int, first: int, noise_n: float, rng):
    """(misses (periods, episodes) N, the period each row predicts (periods,)): the least
    squares predictor fitted on `fit` = (push, path_z), judged on `judged` = (push, path_z)."""
    X, y, _ = features(*fit, delay, history, first, noise_n, rng)
    weights = np.linalg.lstsq(X, y, rcond=None)[0]
    X, y, t = features(*judged, delay, history, first, noise_n, rng)
    episodes_judged = len(judged[0])
    return (y - X @ weights).reshape(-1, episodes_judged), t[::episodes_judged]


def predict_point(cell: Cell, stiffness: float, delays, history: int, seed: int) -> dict:
    """{delay: mean |F - F_target| (N) with bias, and the prediction error alone}."""
    cfg = cell.cfg
    # the settling time the sweep's metrics leave out
    settle_s = inspect.signature(metrics.episode_metrics).parameters["settle_s"].default
    settle = int(round(settle_s / cfg.control_period_s))
    fit_push, fit_path, _ = disturbance(cell, streams.at_stiffnesses(
        cell, [stiffness] * TUNING_EPISODES, "tuning", seed))
    sweep = twin_eval.sweep_episodes(cell, stiffness, seed)
    push, path_z, bias = disturbance(cell, sweep)
    rng = np.random.default_rng(seed)
    out = {"push_peak_to_peak_n": float(np.mean(push.max(1) - push.min(1)))}
    for d in delays:
        miss, t = prediction_miss((fit_push, fit_path), (push, path_z), d, history, settle,
                                  cfg.sensor_noise_std_n, rng)
        true_error = miss - bias[:, t].T  # the force the sensor's own error leaves
        out[f"delay_{d}"] = {"mean_abs_err_n": float(np.mean(np.abs(true_error))),
                             "prediction_only_n": float(np.mean(np.abs(miss)))}
    return out
