"""The classical baseline: driving controllers in the twin, and tuning the PI gains (no JAX)."""

from __future__ import annotations

import itertools
from typing import Callable, Dict, Sequence

import numpy as np

from grind_mjx import controllers, metrics
from grind_mjx import episodes as episode_streams
from grind_mjx.cell import Cell
from grind_mjx.controllers import PIGains
from grind_mjx.batch_twin import BatchTwin

TWIN_BATCH = 128
"""Episodes stepped together by `run_episodes`: beyond this, C MuJoCo's share of a control
period dominates, so larger batches gain little."""


def stateful(act: Callable) -> Callable[[np.ndarray], float]:
    """Wraps `act(obs, memory) -> (action, memory)` as a `Twin.rollout` controller obs -> action
    for one episode.
    Its memory restarts at zeros whenever `reset()` is called on the returned object."""

    class Controller:
        def __init__(self):
            self.reset()

        def reset(self):
            self.memory = np.zeros(controllers.MEMORY_SIZE)

        def __call__(self, obs):
            action, self.memory = act(np.asarray(obs), self.memory)
            return float(np.asarray(action).reshape(-1)[0])

    return Controller()


def run_episodes(cell: Cell, act: Callable, params_list, seed: int = 0,
                 batch: int = TWIN_BATCH) -> np.ndarray:
    """(E, T) normal-force traces of a controller over episodes in the twin (NaN after a
    termination), `batch` episodes at a time on `mujoco.batch`.

    `act(obs (n, obs), memory (n, MEMORY_SIZE)) -> (action (n, 1), memory)`, numpy, as in
    `grind_mjx.controllers`. The sensor noise is drawn from `seed`, so two controllers run
    with one seed meet the same noise as well as the same episodes.
    """
    twin = BatchTwin(cell, min(batch, len(params_list)), seed=seed)
    return twin.run(act, params_list, controllers.MEMORY_SIZE)["normal_force_n"]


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
                  episode_streams.episode_set(cell, episodes, "tuning", seed)]
        for kp, ki in itertools.product(kp_grid, ki_grid):
            gains = PIGains(kp, ki)
            force = run_episodes(cell, lambda o, m, g=gains, c=cell.cfg: controllers.pi_act(
                o, m, c, g, np), params, seed)
            err = metrics.episode_metrics(force, np.array([p.target_force_n for p in params]),
                                          cell.cfg.control_period_s)["mean_abs_err_n"]
            scores.setdefault((kp, ki), []).append(err)
    table = {k: float(np.mean(v)) for k, v in scores.items()}
    best = min(table, key=table.get)
    return {"best": PIGains(*best), "best_mean_abs_err_n": table[best], "table": table}
