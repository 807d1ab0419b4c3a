"""The "history" observation mode: the last H wrench readings and the last H actions, the same
in the twin and in JAX, with the layout policy.json documents."""

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import QUIET
from grind_mjx import control
from grind_mjx.twin.cell import Cell
from grind_mjx.task.config import CellConfig
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin

H = 3
HISTORY = dict(observation_mode="history", history_length=H, path_preview_steps=0)
"""The history layout alone, without the default's path preview after it."""


@pytest.fixture(scope="module")
def history_twin():
    return Twin(Cell.build("planar", **HISTORY, **QUIET))


def test_layout_names_every_entry():
    cfg = CellConfig(**HISTORY)
    layout = cfg.observation_layout
    assert cfg.observation_size == len(layout) == 7 * H
    paper = CellConfig(observation_mode="paper", path_preview_steps=0).observation_layout
    assert layout[:6] == tuple(f"{w}[0]" for w in paper)  # newest first
    assert layout[6] == "Fx/F_max[1]" and layout[-H:] == ("action[1]", "action[2]", "action[3]")


def test_history_shifts_readings_and_actions(history_twin):
    """obs_t holds reading t, t-1, t-2 and the actions a_{t-1}, a_{t-2}, a_{t-3}."""
    twin = history_twin
    actions = np.linspace(-0.8, 0.8, 40)
    trace = twin.rollout(EpisodeParams(0.002, 2500.0, 0.3, 10.0, np.zeros(6)), actions)
    obs = trace["obs"]  # the observation each action was chosen on
    assert obs.shape == (40, 7 * H)
    np.testing.assert_array_equal(obs[0, 6:], 0.0)  # nothing before the episode began
    for t in range(1, 40):
        for k in range(1, H):
            expected = obs[t - k, :6] if t - k >= 0 else np.zeros(6)
            np.testing.assert_array_equal(obs[t, 6 * k:6 * k + 6], expected)
        past = [actions[t - k] if t - k >= 0 else 0.0 for k in range(1, H + 1)]
        np.testing.assert_allclose(obs[t, 6 * H:], past)
    # the newest reading is the wrench the paper's mode would observe
    assert np.allclose(obs[1:, 2] * twin.cfg.force_limit_n, trace["wrench"][:-1, 2], atol=1e-9)


def test_numpy_and_jax_semantics_agree():
    """The shared control functions give the same history in numpy and in jax.numpy."""
    cell = Cell.build("planar", **HISTORY)
    cfg = cell.cfg
    params = EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6))
    rng = np.random.default_rng(0)
    states = {xp: control.initial_control_state(control.as_params(params, xp, xp.float32),
                                                cell.consts, cfg, xp) for xp in (np, jnp)}
    for _ in range(5):
        force, torque, noise = rng.normal(size=3) * 5, rng.normal(size=3) * 0.1, rng.normal(size=6)
        action = rng.uniform(-1, 1)
        out = {}
        for xp in (np, jnp):
            s = control.apply_action(states[xp], xp.asarray(action), cfg, xp)
            obs, states[xp] = control.sensed_observation(xp.asarray(force), xp.asarray(torque), s,
                                                         xp.asarray(noise), cfg, xp)
            out[xp] = np.asarray(obs)
        np.testing.assert_allclose(out[np], out[jnp], rtol=1e-5, atol=1e-6)


def test_pi_reads_the_newest_force_in_history_mode(history_twin):
    from grind_mjx.evaluation import baselines
    from grind_mjx.control import classical

    cfg = history_twin.cfg
    force = baselines.run_episodes(
        history_twin.cell, lambda o, m: classical.pi_act(o, m, cfg, classical.PIGains(), np),
        [EpisodeParams(0.004, 2000.0, 0.3, 10.0, np.zeros(6))])
    assert np.nanmean(np.abs(force[0, 50:] - 10.0)) < 0.3  # PI still holds the force


@pytest.mark.parametrize("value", [0, 65, 2.5])
def test_bad_history_length(value):
    with pytest.raises(ValueError, match="history_length"):
        CellConfig(observation_mode="history", history_length=value).validate()


def test_mjx_reset_observes_the_history_layout():
    """The MJX env starts a history-mode episode with the same first observation as the twin
    (eager reset: no physics step is compiled here)."""
    import jax

    from grind_mjx.mjx.env import GrindEnv

    cell = Cell.build("planar", **HISTORY, **QUIET)
    env = GrindEnv(cell)
    params = EpisodeParams(0.001, 2000.0, 0.3, 10.0, np.zeros(6))
    state = env.reset_with_params(params, jax.random.PRNGKey(0))
    assert env.observation_size == state.obs.shape[0] == 7 * H
    assert state.info["control"].wrench_history.shape == (H, 6)
    np.testing.assert_allclose(np.asarray(state.obs), Twin(cell).reset(params), atol=1e-7)
