"""Shared, module-independent fixtures. Compiled MJX programs are expensive on 2 cores
(15-40 s each), so each is built once per session and shared."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import grind_mjx  # noqa: E402,F401  (sets the XLA CPU flag before JAX is imported)
from grind_mjx.cell import Cell  # noqa: E402

QUIET = dict(sensor_noise_std_n=0.0, sensor_bias_range_n=0.0)
"""Overrides that turn sensor noise off, so two engines can be compared sample by sample."""


@pytest.fixture(scope="session")
def quiet_cells():
    return {wp: Cell.build(wp, **QUIET) for wp in ("planar", "curved")}


@pytest.fixture(scope="session")
def batched_rollouts(quiet_cells):
    """Per workpiece: (env, jit(vmap(rollout))) over a batch of episodes, compiled once."""
    import jax

    from grind_mjx.env import GrindEnv, make_rollout

    out = {}
    for wp, cell in quiet_cells.items():
        env = GrindEnv(cell)
        out[wp] = (env, jax.jit(jax.vmap(make_rollout(env))))
    return out


def stack_params(params_list):
    """EpisodeParams of scalars -> one EpisodeParams of (B,) arrays (float32)."""
    from grind_mjx.control import EpisodeParams

    return EpisodeParams(*(np.asarray(np.stack(x), dtype=np.float32) for x in zip(*params_list)))
