"""Shared, module-independent fixtures. Compiled MJX programs are expensive on 2 cores
(15-40 s each), so each is built once per session and shared."""

import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import grind_mjx  # noqa: E402,F401  (sets the XLA CPU flag before JAX is imported)
from grind_mjx.cell import Cell  # noqa: E402

QUIET = dict(sensor_noise_std_n=0.0, sensor_bias_range_n=0.0)
"""Overrides that turn sensor noise off, so two engines can be compared sample by sample."""

CALIBRATION_TOLERANCE = 0.04
"""Allowed relative error of force / indentation against the set stiffness (N/m). Measured
(2026-12-14, twin): +0.0 % at 300, -0.2 % at 3,000, -3.7 % at 30,000 N/m; the contact's own
compliance (about 1e6 N/m) in series is what takes the stiff end below (assets/README.md)."""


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


# ---------------------------------------------------------------------------------------------
# A SMALL TRAINING RUN THROUGH THE COMMAND LINE, shared by the training and evaluation tests

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL_RUN = ["--preset", "smoke", "--no-plots"]
"""The "smoke" preset: planar, 82k steps, 64 envs (grind_mjx/presets.py)."""


def run_script(script, args, timeout=900, cache=None, wait=True):
    """Runs train.py or evaluate.py in a fresh interpreter (as a user would)."""
    env = {**os.environ, "PYTHONPATH": ROOT}
    if cache:
        env["GRIND_MJX_CACHE"] = cache
    cmd = [sys.executable, os.path.join(ROOT, script), *args]
    if not wait:
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    return subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def train(args, timeout=900, cache=None, wait=True):
    return run_script("train.py", args, timeout, cache, wait)


# Every script the suite starts shares one fresh persistent compilation cache, never the
# user's own (~/.cache/grind_mjx), so a run of the suite neither reads nor fills it.
os.environ["GRIND_MJX_CACHE"] = tempfile.mkdtemp(prefix="grind_mjx_test_cache_")


@pytest.fixture(scope="session")
def cache():
    """The persistent compilation cache shared by every run of the session."""
    return os.environ["GRIND_MJX_CACHE"]


@pytest.fixture(scope="session")
def first_run(tmp_path_factory, cache):
    """(run_dir, stdout) of one small training run (planar, 82k steps, about 2-4 minutes)."""
    run_dir = str(tmp_path_factory.mktemp("runs") / "a")
    out = train(SMALL_RUN + ["--run-dir", run_dir], cache=cache)
    assert out.returncode == 0, out.stdout + out.stderr
    return run_dir, out.stdout
