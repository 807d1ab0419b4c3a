"""The export of brax's policy, without any MJX: an untrained network of the paper's widths
on the default observation is written to policy.npz / policy.json / policy.onnx, and numpy,
ONNX Runtime, brax's own network, the network rebuilt from the export and the float32
single-observation path all act alike."""

import jax
import jax.numpy as jnp
import numpy as np

from grind_mjx import policy_io
from grind_mjx.training import policy as training_policy
from grind_mjx.training.run_config import RunConfig


def test_an_untrained_policys_export_acts_as_brax_does_in_numpy_jax_and_onnx(tmp_path):
    import onnxruntime
    from brax.training.acme import running_statistics, specs

    run_cfg = RunConfig()
    n = run_cfg.env.observation_size
    nets = training_policy.network_factory(run_cfg)(
        n, 1, preprocess_observations_fn=running_statistics.normalize)
    obs = jax.random.uniform(jax.random.PRNGKey(0), (64, n), minval=-1.0, maxval=1.0)
    normalizer = running_statistics.update(
        running_statistics.init_state(specs.Array((n,), jnp.dtype("float32"))), obs * 0.3 + 0.1)
    params = nets.policy_network.init(jax.random.PRNGKey(1))
    training_policy.export_policy(str(tmp_path), run_cfg, (normalizer, params, None), 7, {})

    policy = policy_io.load(str(tmp_path / "policy.npz"))
    assert policy.observation_size == n and policy.meta["trained_env_steps"] == 7
    assert policy.meta["observation"]["layout"] == list(run_cfg.env.observation_layout)
    act = training_policy.deterministic_act(run_cfg)
    from_brax = np.asarray(jax.vmap(lambda o: act(o, jnp.zeros(1), (normalizer, params))[0])(obs))
    exported = training_policy.brax_params_from_export(policy)
    from_export = np.asarray(jax.vmap(lambda o: act(o, jnp.zeros(1), exported)[0])(obs))
    np.testing.assert_allclose(policy(np.asarray(obs)), from_brax, atol=1e-5)
    np.testing.assert_allclose(from_export, from_brax, atol=1e-5)
    assert np.std(from_brax) > 1e-3, "a network that ignores its input would pass the above"
    session = onnxruntime.InferenceSession(str(tmp_path / "policy.onnx"),
                                           providers=["CPUExecutionProvider"])
    (from_onnx,) = session.run(None, {policy_io.ONNX_INPUT: np.asarray(obs, np.float32)})
    np.testing.assert_allclose(from_onnx, from_brax, atol=1e-5)
    # the control loop's float32 path, one observation at a time, and again (its buffers)
    for _ in range(2):
        one_by_one = np.stack([policy.act_one(o) for o in np.asarray(obs)])
        np.testing.assert_allclose(one_by_one, from_brax, atol=1e-5)
    assert one_by_one.shape == (len(obs), 1) and one_by_one.dtype == np.float64
