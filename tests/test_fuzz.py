"""Fuzzing: random valid configs and episode parameters at the edges of what a user may set.

Stiffness 100-100,000 N/m (log-uniform), initial offsets +-20 mm, friction 0-1, sensor bias and
noise, random dz. For every case: no non-finite value reaches an observation or a reward, and
every unsafe state (|normal force| above the safety limit, or a diverged simulation) ends its
episode at that step. Each parametrised case is one test, so the count shows in pytest's
summary line.

The MJX cases reuse the suite's compiled batch rollout (3 episodes x 200 steps, noise-free
config); configs (noise, dz_max, target force, safety limit, damping) are fuzzed in the twin,
which runs the same control semantics and needs no compile per config.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import stack_params
from grind_mjx.twin.cell import Cell
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin

MJX_BATCHES = 4
"""Batches of 3 episodes per workpiece in MJX."""
TWIN_CONFIGS = 12
"""Random configs, one episode each, in the twin."""
BATCH = 3  # the shape the shared rollout is compiled for (tests/test_mjx_env.py)


def edge_episode(rng: np.random.Generator) -> EpisodeParams:
    """Episode parameters from the edge ranges (beyond the training ranges)."""
    return EpisodeParams(offset_m=rng.uniform(-0.02, 0.02),
                         stiffness_n_per_m=float(np.exp(rng.uniform(np.log(100), np.log(1e5)))),
                         friction=rng.uniform(0.0, 1.0), target_force_n=10.0,
                         sensor_bias=rng.uniform(-0.5, 0.5, 6))


def edge_actions(rng: np.random.Generator, steps: int) -> np.ndarray:
    """dz in [-1, 1]: a random mix of holding, pressing, lifting and noise."""
    kind = rng.integers(4)
    if kind == 0:
        return rng.uniform(-1, 1, steps)
    if kind == 1:
        return np.ones(steps)
    if kind == 2:
        return -np.ones(steps)
    return np.clip(np.cumsum(rng.normal(0, 0.2, steps)), -1, 1)


def check_trace(normal_force, done, obs, reward, safety_force_n):
    """The invariants, on (T,) arrays of one episode (MJX runs on after `done`; only the
    steps up to the first `done` are the episode)."""
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
    end = int(np.argmax(done)) if np.any(done) else len(done) - 1
    episode = normal_force[:end + 1]
    unsafe = ~np.isfinite(episode) | (np.abs(episode) > safety_force_n)
    # every unsafe step is the episode's last: it ended there
    assert not np.any(unsafe[:-1]), np.flatnonzero(unsafe)
    if unsafe[-1]:
        assert done[end]


@pytest.mark.parametrize("workpiece", ["planar", "curved"])
@pytest.mark.parametrize("batch", range(MJX_BATCHES))
def test_mjx_edge_episodes(batched_rollouts, workpiece, batch):
    env, rollout = batched_rollouts[workpiece]
    rng = np.random.default_rng(1000 * batch + (workpiece == "curved"))
    episodes = [edge_episode(rng) for _ in range(BATCH)]
    actions = np.stack([edge_actions(rng, env.cfg.episode_steps) for _ in range(BATCH)])
    trace = rollout(stack_params(episodes), jnp.asarray(actions, jnp.float32),
                    jax.random.split(jax.random.PRNGKey(batch), BATCH))
    trace = {k: np.asarray(v) for k, v in trace.items()}
    for i in range(BATCH):
        check_trace(trace["normal_force_n"][i], trace["done"][i], trace["obs"][i],
                    trace["reward"][i], env.cfg.safety_force_n)


def edge_config(rng: np.random.Generator) -> dict:
    """Overrides of valid config fields, drawn toward their edges."""
    target = float(rng.uniform(2.0, 40.0))
    return dict(sensor_noise_std_n=float(rng.choice([0.0, rng.uniform(0, 2.0)])),
                sensor_bias_range_n=float(rng.uniform(0, 1.0)),
                target_force_n=target, target_force_range_n=(target, target),
                stiffness_range_n_per_m=(100.0, 100000.0), friction_range=(1e-3, 1.0),
                initial_offset_range_m=0.02, dz_max_m=float(rng.uniform(1e-4, 2e-3)),
                safety_force_n=float(rng.uniform(1.5 * target, 200.0)),
                workpiece_damping_ratio=float(rng.uniform(0.05, 2.0)))


@pytest.mark.parametrize("case", range(TWIN_CONFIGS))
def test_twin_edge_configs(case):
    rng = np.random.default_rng(case)
    workpiece = ("planar", "curved")[case % 2]
    overrides = edge_config(rng)
    twin = Twin(Cell.build(workpiece, **overrides), seed=case)
    trace = twin.rollout(twin.sample_params(), edge_actions(rng, twin.cfg.episode_steps))
    steps = len(trace["reward"])
    done = np.zeros(steps, bool)
    done[-1] = steps < twin.cfg.episode_steps  # the twin's trace stops at a termination
    check_trace(trace["normal_force_n"], done, trace["obs"], trace["reward"],
                overrides["safety_force_n"])
    if done[-1]:  # it stopped early, so the last state was unsafe
        assert abs(trace["normal_force_n"][-1]) > overrides["safety_force_n"] or not np.isfinite(
            trace["wrench"][-1]).all()
