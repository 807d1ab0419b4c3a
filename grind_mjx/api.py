"""One-call helpers: build the MJX environment or the twin, roll out a dz sequence in either.

    import grind_mjx
    env = grind_mjx.make_env("curved", stiffness_range_n_per_m=(500.0, 8000.0))
    twin = grind_mjx.make_twin("curved")
    trace = grind_mjx.rollout_dz(env, dz)   # or rollout_dz(twin, dz); same keys, numpy arrays
"""

from __future__ import annotations

from typing import Dict, Optional

import numpy as np

from grind_mjx import control
from grind_mjx.control import streams
from grind_mjx.control.state import EpisodeParams
from grind_mjx.task.config import CellConfig
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin


def make_env(workpiece: str = "planar", cfg: Optional[CellConfig] = None, **overrides):
    """The MJX environment (`grind_mjx.mjx.env.GrindEnv`) for a workpiece."""
    from grind_mjx.mjx.env import GrindEnv

    return GrindEnv(Cell.build(workpiece, cfg, **overrides))


def make_twin(workpiece: str = "planar", cfg: Optional[CellConfig] = None, seed: int = 0,
              **overrides) -> Twin:
    """The plain-MuJoCo twin for a workpiece (no JAX)."""
    return Twin(Cell.build(workpiece, cfg, **overrides), seed=seed)


def sample_params(cell: Cell, seed: int) -> EpisodeParams:
    """One episode's parameters drawn with numpy from the cell's distributions and parts (the
    "user" stream of `grind_mjx.control.streams`)."""
    return streams.episode_set(cell, 1, "user", seed)[0]


def rollout_dz(target, dz: np.ndarray, params: Optional[EpisodeParams] = None,
               seed: int = 0) -> Dict[str, np.ndarray]:
    """Rolls out a dz-action sequence (T,) in [-1, 1] in an MJX env or a twin.

    `params` default to a draw from `seed`. Returns numpy arrays: "normal_force_n" (T,),
    "force_error_n", "in_contact", "reward", "wrench" (T, 6) (gravity-compensated, noise-free,
    N and N m), "tcp_pos_m" (T, 3), "obs" (T, obs). The twin's trace stops at a termination;
    the MJX trace runs on and marks it in "done".
    """
    dz = np.asarray(dz, dtype=np.float64)
    if dz.ndim != 1 or not np.all(np.isfinite(dz)):
        raise ValueError(f"dz must be a 1-D finite sequence, got shape {dz.shape}")
    params = params if params is not None else sample_params(target.cell, seed)
    if isinstance(target, Twin):
        return target.rollout(params, dz)
    import jax

    from grind_mjx.mjx.rollout import dz_rollout

    rollout = dz_rollout(target)
    params = control.as_params(params, np, np.float32)
    trace = rollout(params, jax.numpy.asarray(dz, dtype=jax.numpy.float32),
                    jax.random.PRNGKey(seed))
    return {k: np.asarray(v) for k, v in trace.items()}
