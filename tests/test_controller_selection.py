"""Small contracts of the MJX side that need no compiled step: the one controller table
selects each controller per episode in JAX as in numpy, the dz rollout is made once per
environment, and the training wrapper refuses what it does not use."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from grind_mjx.control import classical
from grind_mjx.control.classical import CONTROLLERS
from grind_mjx.training.run_config import RunConfig


def test_the_combined_act_picks_each_controller_of_the_one_table():
    from brax.training.acme import running_statistics, specs

    from grind_mjx.training import policy
    from grind_mjx.training.evaluator import combined_act

    run_cfg = RunConfig()
    cfg, gains = run_cfg.env, classical.PIGains(0.1, 0.4)
    n = cfg.observation_size
    obs = np.random.default_rng(0).uniform(-0.05, 0.05, n)
    obs[2] = (cfg.target_force_n + 0.2) / cfg.force_limit_n  # the newest normal force: 0.2 N over
    obs = jnp.asarray(obs, jnp.float32)
    memory = jnp.asarray([0.3, 0.1, 0.2], jnp.float32)
    nets = policy.network_factory(run_cfg)(
        n, 1, preprocess_observations_fn=running_statistics.normalize)
    ppo_params = (running_statistics.init_state(specs.Array((n,), jnp.dtype("float32"))),
                  nets.policy_network.init(jax.random.PRNGKey(0)))
    act_ppo = policy.deterministic_act(run_cfg)
    act = combined_act(act_ppo, cfg, gains)
    table = classical.controller_table(
        cfg, gains, lambda o: act_ppo(o, memory, ppo_params)[0], jnp)
    actions = {}
    for index, name in enumerate(CONTROLLERS):
        got_action, got_memory = act(obs, memory, index, ppo_params)
        want_action, want_memory = table[name](obs, memory)
        np.testing.assert_allclose(got_action, want_action, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(got_memory, want_memory, atol=1e-6, err_msg=name)
        actions[name] = float(got_action[0])
    assert len(set(actions.values())) == len(CONTROLLERS), actions  # four different answers


@pytest.fixture(scope="module")
def planar_env():
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.twin.cell import Cell

    return GrindEnv(Cell.build("planar"))


def test_the_dz_rollout_is_made_once_per_environment(planar_env):
    from grind_mjx.mjx.rollout import dz_rollout

    assert dz_rollout(planar_env) is dz_rollout(planar_env)


def test_the_training_wrapper_refuses_a_randomisation_function(planar_env):
    from grind_mjx.mjx.wrappers import PrivilegedCriticWrapper, wrap_for_training

    with pytest.raises(ValueError, match="randomization_fn"):
        wrap_for_training(planar_env, episode_length=3, randomization_fn=lambda *a: a)
    sizes = PrivilegedCriticWrapper(planar_env).observation_size
    assert sizes["state"] == planar_env.observation_size
    assert sizes["privileged_state"] > sizes["state"]
