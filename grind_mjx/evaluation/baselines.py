"""The classical baseline: driving controllers in the twin, and tuning the PI gains (no JAX)."""

from __future__ import annotations

import itertools
from typing import Callable, Dict, Sequence

import numpy as np

from grind_mjx.control import classical, streams
from grind_mjx.control.classical import GainSchedule, PIGains
from grind_mjx.control.state import EpisodeParams
from grind_mjx.task import metrics
from grind_mjx.twin.batch_twin import BatchTwin
from grind_mjx.twin.cell import Cell

TWIN_BATCH = 128
"""Episodes stepped together by `run_episodes`: beyond this, C MuJoCo's share of a control
period dominates, so larger batches gain little."""


def stateful(act: Callable, params: EpisodeParams) -> Callable[[np.ndarray], float]:
    """Wraps `act(obs, memory) -> (action, memory)` as a `Twin.rollout` controller obs -> action
    for the episode `params`.
    Its memory restarts at `classical.initial_memory` whenever `reset()` is called on the
    returned object."""

    class Controller:
        def __init__(self):
            self.reset()

        def reset(self):
            self.memory = classical.initial_memory(
                np.asarray(params.stiffness_n_per_m, np.float64), classical.TUNED_SCHEDULE,
                np)

        def __call__(self, obs):
            action, self.memory = act(np.asarray(obs), self.memory)
            return float(np.asarray(action).reshape(-1)[0])

    return Controller()


def run_episodes(cell: Cell, act: Callable, params_list, seed: int = 0,
                 batch: int = TWIN_BATCH) -> np.ndarray:
    """(E, T) normal-force traces of a controller over episodes in the twin (NaN after a
    termination), `batch` episodes at a time on `mujoco.batch` (`run_episode_traces`)."""
    return run_episode_traces(cell, act, params_list, seed, batch)["normal_force_n"]


def run_episode_traces(cell: Cell, act: Callable, params_list, seed: int = 0,
                       batch: int = TWIN_BATCH) -> Dict[str, np.ndarray]:
    """Every (E, T) trace of `BatchTwin.run` ("normal_force_n", "action", ...) of a controller
    over episodes in the twin, `batch` episodes at a time on `mujoco.batch`.

    `act(obs (n, obs), memory (n, MEMORY_SIZE)) -> (action (n, 1), memory)`, numpy, as in
    `grind_mjx.control.classical`; each episode's memory starts as `classical.initial_memory`
    with the tuned schedule. The sensor noise is drawn from `seed`, so two controllers run with one
    seed meet the same noise as well as the same episodes.
    """
    twin = BatchTwin(cell, min(batch, len(params_list)), seed=seed)
    stiffness = np.array([float(p.stiffness_n_per_m) for p in params_list])
    memory = classical.initial_memory(stiffness, classical.TUNED_SCHEDULE, np)
    return twin.run(act, params_list, memory)


def tune_pi(kp_grid: Sequence[float] = (0.0, 0.05, 0.1, 0.2, 0.4),
            ki_grid: Sequence[float] = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7),
            workpieces: Sequence[str] = ("planar", "curved"), episodes: int = 4,
            seed: int = 0) -> Dict[str, object]:
    """Grid search of the PI gains at the nominal stiffness in the twin.

    Every (kp, ki) pair meets the same episodes: each workpiece, `episodes` draws of the
    "tuning" stream (never evaluated on) with the stiffness fixed at the nominal value. The
    score is the mean |F - F_target| after the 0.5 s settling time, averaged over the
    workpieces.
    """
    scores = {}
    for wp in workpieces:
        cell = Cell.build(wp)
        k_nom = cell.cfg.stiffness_nominal_n_per_m
        params = [p._replace(stiffness_n_per_m=k_nom) for p in
                  streams.episode_set(cell, episodes, "tuning", seed)]
        for kp, ki in itertools.product(kp_grid, ki_grid):
            gains = PIGains(kp, ki)
            force = run_episodes(cell, lambda o, m, g=gains, c=cell.cfg: classical.pi_act(
                o, m, c, g, np), params, seed)
            err = metrics.episode_metrics(force, np.array([p.target_force_n for p in params]),
                                          cell.cfg.control_period_s)["mean_abs_err_n"]
            scores.setdefault((kp, ki), []).append(err)
    table = {k: float(np.mean(v)) for k, v in scores.items()}
    best = min(table, key=table.get)
    return {"best": PIGains(*best), "best_mean_abs_err_n": table[best], "table": table}


SCHEDULE_KP_GRID = (0.0, 0.1, 0.3)
SCHEDULE_KI_GRID = tuple(float(v) for v in np.round(np.geomspace(0.02, 2.0, 11), 4))
"""The (kp, ki) grid searched in every band of the schedule: ki over two decades, since the
force's answer to a dz grows about 60-fold from 300 to 30,000 N/m (k in series with the arm)."""


def tune_schedule(edges_n_per_m: Sequence[float] = classical.SCHEDULE_EDGES_N_PER_M,
                  stiffness_range_n_per_m=(300.0, 30000.0),
                  kp_grid: Sequence[float] = SCHEDULE_KP_GRID,
                  ki_grid: Sequence[float] = SCHEDULE_KI_GRID,
                  workpieces: Sequence[str] = ("planar", "curved", "procedural"),
                  episodes: int = 12, seed: int = 0, env_cfg=None,
                  log=None) -> Dict[str, object]:
    """Grid search of the PI gains in each stiffness band, in the twin: the scheduled PI.

    Each band's tuning episodes: `episodes` draws of the "tuning" stream per workpiece (never
    evaluated on), at stiffnesses log-spaced over the band, each started as the sweep starts
    its episodes (`streams.at_stiffnesses`). Every (kp, ki) pair of a band meets the same
    episodes; the score is the mean |F - F_target| after the 0.5 s settling
    time (a termination counts as the whole target), averaged over the workpieces.
    `env_cfg` (a `CellConfig`, default the defaults) sets the sensor the episodes meet: tune
    on the sensor the schedule will be judged with (its delay and drift are drawn per episode).
    Returns {"schedule": GainSchedule, "bands": [{low, high, best, score, table}]}.
    """
    bounds = [stiffness_range_n_per_m[0], *edges_n_per_m, stiffness_range_n_per_m[1]]
    grid = list(itertools.product(kp_grid, ki_grid))
    cells = {wp: Cell.build(wp, env_cfg) for wp in workpieces}
    bands = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        scores = {g: [] for g in grid}
        for wp, cell in cells.items():
            params = streams.at_stiffnesses(cell, np.geomspace(lo, hi, episodes),
                                                    "tuning", seed)
            # every gain pair at once: one batch of len(grid) x episodes rows
            rows = [p for _ in grid for p in params]
            kp = np.repeat([g[0] for g in grid], len(params))
            ki = np.repeat([g[1] for g in grid], len(params))
            memory = np.stack([np.zeros(len(rows)), kp, ki], axis=-1)
            force = BatchTwin(cell, min(2 * TWIN_BATCH, len(rows)), seed=seed).run(
                lambda o, m, c=cell.cfg: classical.scheduled_pi_act(o, m, c, np), rows,
                memory)["normal_force_n"]
            for i, g in enumerate(grid):
                sl = slice(i * len(params), (i + 1) * len(params))
                scores[g].append(metrics.episode_metrics(
                    force[sl], np.array([p.target_force_n for p in params]),
                    cell.cfg.control_period_s)["mean_abs_err_n"])
        table = {g: float(np.mean(v)) for g, v in scores.items()}
        best = min(table, key=table.get)
        bands.append({"low_n_per_m": lo, "high_n_per_m": hi, "best": PIGains(*best),
                      "best_mean_abs_err_n": table[best], "table": table})
        if log:
            log(f"band {lo:7.0f}-{hi:7.0f} N/m: best kp {best[0]}, ki {best[1]} "
                f"({table[best]:.3f} N)")
    schedule = GainSchedule(tuple(float(e) for e in edges_n_per_m),
                            tuple(b["best"] for b in bands))
    return {"schedule": schedule, "bands": bands}
