"""The asymmetric actor-critic (`ppo.privileged_critic`): what the critic is told, and that the
policy, its export and the evaluation rollouts still read only what a real cell measures."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import WRAPPED_BATCH

from grind_mjx import control, policy_io
from grind_mjx.task.config import MAX_SENSOR_DELAY_STEPS
from grind_mjx.training import policy as training
from grind_mjx.training.policy import brax_params_from_export
from grind_mjx.training.run_config import PPOConfig, RunConfig

EXTRA = len(control.PRIVILEGED_LAYOUT)


@pytest.fixture(scope="module")
def privileged_step(wrapped_mixed):
    """(env, wrapped env, state after one control period) of the mixed cell wrapped as
    training wraps it with the privileged critic's observation, WRAPPED_BATCH environments."""
    env, wrapped, reset, step = wrapped_mixed
    state = reset(jax.random.split(jax.random.PRNGKey(5), WRAPPED_BATCH))
    # 0.6 of dz_max per period: the head is pressed into every part, so forces differ
    state = step(state, jnp.full((WRAPPED_BATCH, 1), 0.6, jnp.float32))  # step's compiled dtype
    return env, wrapped, jax.device_get(state)


def test_the_critic_is_told_stiffness_delay_and_the_true_force(privileged_step):
    env, wrapped, state = privileged_step
    n = env.observation_size
    assert wrapped.observation_size == {"state": n, "privileged_state": n + EXTRA}
    obs = state.obs
    assert obs["state"].shape == (WRAPPED_BATCH, n)
    assert obs["privileged_state"].shape == (WRAPPED_BATCH, n + EXTRA)
    # the critic's input starts with exactly the policy's
    np.testing.assert_array_equal(obs["privileged_state"][:, :n], obs["state"])
    extra = obs["privileged_state"][:, n:]
    cstate, cfg = state.info["control"], env.cfg
    params = cstate.params
    layout = control.PRIVILEGED_LAYOUT
    np.testing.assert_allclose(
        extra[:, layout.index("log10(k/k_nominal)")],
        np.log10(params.stiffness_n_per_m / cfg.stiffness_nominal_n_per_m), atol=1e-6)
    assert np.ptp(extra[:, 0]) > 0.1, "each episode's own stiffness reaches the critic"
    np.testing.assert_array_equal(extra[:, layout.index("sensor_delay/max_delay")],
                                  params.sensor_delay_steps / MAX_SENSOR_DELAY_STEPS)
    # the noise-free wrench the reward is computed from, over the limits
    np.testing.assert_allclose(extra[:, layout.index("Fz_true/F_max")],
                               np.clip(state.info["wrench"][:, 2] / cfg.force_limit_n, -1, 1),
                               atol=1e-6)
    error = state.metrics["force_error_n"] / params.target_force_n
    assert np.ptp(error) > 0.01
    np.testing.assert_allclose(extra[:, layout.index("(F_n - F_target)/F_target")], error,
                               atol=1e-6)
    np.testing.assert_allclose(extra[:, layout.index("step/episode_steps")],
                               cstate.step / cfg.episode_steps)


def test_the_policy_and_its_export_read_only_the_cells_observation(privileged_step, tmp_path):
    """brax's own networks under the privileged critic: the value reads the privileged part,
    the policy does not, and the export (normaliser included) is the policy's alone."""
    from brax.training.acme import specs
    from brax.training.acme import running_statistics

    env, _, state = privileged_step
    obs = state.obs
    n = env.observation_size
    cfg = RunConfig(env=env.cfg, ppo=PPOConfig(privileged_critic=True,
                                               policy_hidden_sizes=(32, 32),
                                               value_hidden_sizes=(32,)))
    shapes = {k: v.shape[1:] for k, v in obs.items()}
    nets = training.network_factory(cfg)(shapes, 1,
                                         preprocess_observations_fn=running_statistics.normalize)
    normalizer = running_statistics.init_state(
        {k: specs.Array(s, jnp.dtype("float32")) for k, s in shapes.items()})
    normalizer = running_statistics.update(normalizer, obs)
    policy_params = nets.policy_network.init(jax.random.PRNGKey(0))
    value_params = nets.value_network.init(jax.random.PRNGKey(1))

    more = np.array(obs["privileged_state"])
    more[:, n:] += 0.5
    told_more = {**obs, "privileged_state": more}
    value = nets.value_network.apply(normalizer, value_params, obs)
    assert value.shape == (WRAPPED_BATCH,)
    assert np.max(np.abs(nets.value_network.apply(normalizer, value_params, told_more)
                         - value)) > 1e-4, "the critic reads the privileged numbers"
    logits = nets.policy_network.apply(normalizer, policy_params, obs)
    np.testing.assert_array_equal(nets.policy_network.apply(normalizer, policy_params, told_more),
                                  logits)

    training.export_policy(str(tmp_path), cfg, (normalizer, policy_params, value_params), 0, {})
    policy = policy_io.load(str(tmp_path / "policy.npz"))
    assert policy.observation_size == n and len(policy.obs_mean) == n
    act = training.deterministic_act(cfg)
    from_training = jax.vmap(lambda o: act(o, jnp.zeros(1), (normalizer, policy_params))[0])(
        obs["state"])
    exported = brax_params_from_export(policy)
    from_export = jax.vmap(lambda o: act(o, jnp.zeros(1), exported)[0])(obs["state"])
    np.testing.assert_allclose(policy(np.asarray(obs["state"])), from_training, atol=1e-5)
    np.testing.assert_allclose(from_export, from_training, atol=1e-5)


def test_privileged_critic_must_be_a_boolean():
    with pytest.raises(ValueError, match="ppo.privileged_critic must be true or false"):
        PPOConfig(privileged_critic="yes").validate()
