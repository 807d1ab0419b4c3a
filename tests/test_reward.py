"""The reward's terms: the action-rate term is the squared change of the clipped action, the
precision term a Gaussian kernel of the force error, each the same in numpy and in JAX,
weighted into the reward by `reward_scales`."""

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import QUIET
from grind_mjx import control
from grind_mjx.twin.cell import Cell
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin

ACTION_RATE_WEIGHT = 2.5


@pytest.fixture(scope="module")
def penalised_twin():
    scales = (("force_error", 1.0), ("termination", 1.0), ("action_rate", ACTION_RATE_WEIGHT))
    return Twin(Cell.build("planar", reward_scales=scales, **QUIET))


def test_action_rate_is_the_squared_change_of_the_applied_action(penalised_twin):
    twin = penalised_twin
    twin.reset(EpisodeParams(0.0, 2500.0, 0.3, 10.0, np.zeros(6)))
    actions = [0.3, -0.2, 1.7, 0.9, 0.9, -0.05]  # 1.7 is applied as 1
    applied = np.clip(actions, -1.0, 1.0)
    before = 0.0
    for action, a in zip(actions, applied):
        _, reward, done, info = twin.step(action)
        terms = info["terms"]
        assert not done
        np.testing.assert_allclose(terms["action_rate"], -(a - before) ** 2, rtol=1e-12)
        np.testing.assert_allclose(
            reward, terms["force_error"] + ACTION_RATE_WEIGHT * terms["action_rate"], rtol=1e-12)
        before = a
    assert twin.reset() is not None and twin.state.action_change == 0.0  # a new episode


def test_action_rate_agrees_in_numpy_and_jax():
    cell = Cell.build("planar")
    params = EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6))
    states = {xp: control.initial_control_state(control.as_params(params, xp, xp.float32),
                                                cell.consts, cell.cfg, xp) for xp in (np, jnp)}
    for action in (0.4, -0.7, 0.1):
        terms = {}
        for xp in (np, jnp):
            states[xp] = control.apply_action(states[xp], xp.asarray(action), cell.cfg, xp)
            terms[xp] = control.reward_terms(xp.asarray(11.0), xp.asarray(10.0), xp.asarray(0.0),
                                             10, states[xp].action_change, cell.cfg, xp)
        np.testing.assert_allclose(np.asarray(terms[jnp]["action_rate"]),
                                   terms[np]["action_rate"], rtol=1e-6)


def test_the_default_reward_leaves_the_action_rate_out():
    cfg = CellConfig()
    assert cfg.reward_scale_map["action_rate"] == 0.0
    two_terms = with_overrides(cfg, {"reward_scales": (("force_error", 1.0), ("termination", 1.0))})
    assert two_terms.validate().reward_scale_map == cfg.reward_scale_map


@pytest.mark.parametrize("scales", [
    (("force_error", 1.0), ("termination", 1.0), ("jerk", 1.0)),
    (("force_error", 1.0), ("force_error", 1.0), ("termination", 1.0)),
    (("force_error", 1.0), ("action_rate", 1.0)),
    (("force_error", 1.0), ("termination", 1.0), ("action_rate", float("nan"))),
])
def test_bad_reward_scales_are_named(scales):
    with pytest.raises(ValueError, match="reward_scales"):
        with_overrides(CellConfig(), {"reward_scales": scales}).validate()


@pytest.mark.parametrize("width_n", [0.2, 0.5])
def test_force_precision_is_a_kernel_of_the_force_error_in_numpy_and_jax(width_n):
    cfg = Cell.build("planar", precision_width_n=width_n).cfg
    force = np.array([10.0, 10.1, 9.8, 10.0 + width_n, 13.0, np.nan])
    expected = np.exp(-((force - 10.0) / width_n) ** 2)
    expected[-1] = 0.0  # a non-finite force earns nothing
    for xp in (np, jnp):
        terms = control.reward_terms(xp.asarray(force), xp.asarray(10.0), xp.zeros(6), 10,
                                     xp.zeros(6), cfg, xp)
        # float32 in JAX: 10.1 - 10.0 is 0.1 to 4e-6 there
        np.testing.assert_allclose(np.asarray(terms["force_precision"]), expected,
                                   rtol=1e-12 if xp is np else 1e-4, atol=1e-7)
    assert expected[3] == pytest.approx(np.exp(-1.0))  # one width off: 1/e
    assert expected[4] < 1e-6  # far outside the band: flat, nothing to gain or lose


def test_force_precision_is_weighted_into_the_twin_reward():
    scales = (("force_error", 1.0), ("termination", 1.0), ("force_precision", 0.3))
    twin = Twin(Cell.build("planar", reward_scales=scales, **QUIET))
    twin.reset(EpisodeParams(0.0, 2500.0, 0.3, 10.0, np.zeros(6)))
    for action in (0.2, 0.2, -0.1):
        _, reward, _, info = twin.step(action)
        terms = info["terms"]
        error = info["metrics"]["force_error_n"]
        np.testing.assert_allclose(terms["force_precision"], np.exp(-(error / 0.2) ** 2),
                                   rtol=1e-9)
        np.testing.assert_allclose(reward, terms["force_error"] + 0.3 * terms["force_precision"],
                                   rtol=1e-12)
    assert CellConfig().reward_scale_map["force_precision"] == 0.0  # off by default


def test_a_bad_precision_width_is_named():
    with pytest.raises(ValueError, match="precision_width_n"):
        with_overrides(CellConfig(), {"precision_width_n": 0.0}).validate()
