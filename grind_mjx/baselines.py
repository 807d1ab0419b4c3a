"""The classical baseline: driving controllers in the twin, and tuning the PI gains (no JAX)."""

from __future__ import annotations

import itertools
from typing import Callable, Dict, Sequence

import numpy as np

from grind_mjx import controllers, metrics
from grind_mjx import episodes as episode_streams
from grind_mjx.cell import Cell
from grind_mjx.controllers import PIGains
from grind_mjx.twin import Twin


def stateful(act: Callable) -> Callable[[np.ndarray], float]:
    """Wraps `act(obs, memory) -> (action, memory)` as a `Twin.rollout` controller obs -> action.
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


def run_episodes(twin: Twin, controller, params_list) -> np.ndarray:
    """(E, T) normal-force traces of a controller over episodes (NaN after a termination)."""
    steps = twin.cfg.episode_steps
    out = np.full((len(params_list), steps), np.nan)
    for i, params in enumerate(params_list):
        if hasattr(controller, "reset"):
            controller.reset()
        trace = twin.rollout(params, controller)
        out[i, :len(trace["normal_force_n"])] = trace["normal_force_n"]
    return out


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
        twin = Twin(cell, seed=seed)
        k_nom = cell.cfg.stiffness_nominal_n_per_m
        params = [p._replace(stiffness_n_per_m=k_nom) for p in
                  episode_streams.episode_set(cell, episodes, "tuning", seed)]
        for kp, ki in itertools.product(kp_grid, ki_grid):
            gains = PIGains(kp, ki)
            ctrl = stateful(lambda o, m, g=gains, c=cell.cfg: controllers.pi_act(o, m, c, g, np))
            force = run_episodes(twin, ctrl, params)
            err = metrics.episode_metrics(force, np.array([p.target_force_n for p in params]),
                                          cell.cfg.control_period_s)["mean_abs_err_n"]
            scores.setdefault((kp, ki), []).append(err)
    table = {k: float(np.mean(v)) for k, v in scores.items()}
    best = min(table, key=table.get)
    return {"best": PIGains(*best), "best_mean_abs_err_n": table[best], "table": table}
