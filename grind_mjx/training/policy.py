"""The policy: brax's PPO networks with the paper's widths, the deterministic act, and the
export to policy.npz / policy.json / policy.onnx (and back into brax's parameters)."""

from __future__ import annotations

import functools
import os
from typing import Dict

from grind_mjx import runtime

runtime.import_mjx()  # quietly, and with XLA's flags, before brax (which imports MJX)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from brax.training import types as brax_types  # noqa: E402
from brax.training.acme import running_statistics  # noqa: E402
from brax.training.agents.ppo import networks as ppo_networks  # noqa: E402
from brax.training.networks import normalizer_select  # noqa: E402

from grind_mjx import policy_io  # noqa: E402
from grind_mjx.task.config import MAX_SENSOR_DELAY_STEPS  # noqa: E402
from grind_mjx.task.overrides import to_jsonable  # noqa: E402
from grind_mjx.training.run_config import RunConfig  # noqa: E402


def network_factory(run_cfg: RunConfig):
    """brax's PPO networks with the paper's widths and ReLU, tanh-normal (softplus scale).

    Under `ppo.privileged_critic` the value network reads the observation's
    "privileged_state" (`grind_mjx.mjx.wrappers.PrivilegedCriticWrapper`); the policy always
    reads "state", the observation a real cell has (brax picks the key only when the
    observation is a dict)."""
    return functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(run_cfg.ppo.policy_hidden_sizes),
        value_hidden_layer_sizes=tuple(run_cfg.ppo.value_hidden_sizes),
        activation=jax.nn.relu, policy_obs_key="state",
        value_obs_key="privileged_state" if run_cfg.ppo.privileged_critic else "state")


def _policy_normalizer(normalizer):
    """The policy's part of brax's observation statistics: under a privileged critic brax
    keeps them per observation key, and the policy's are those of "state"."""
    if isinstance(normalizer.mean, dict):
        return normalizer_select(normalizer, "state")
    return normalizer


def deterministic_act(run_cfg: RunConfig, env_cfg=None):
    """`act(obs, memory, params)` for `make_closed_loop_rollout`: brax's policy at its mode."""
    env_cfg = env_cfg or run_cfg.env
    nets = network_factory(run_cfg)(env_cfg.observation_size, 1,
                                    preprocess_observations_fn=_preprocess(run_cfg))

    def act(obs, memory, params):
        # params[0]: the statistics of a training run (per key under a privileged critic) or
        # of an export (the policy's own); either way the policy normalises with its own.
        logits = nets.policy_network.apply(_policy_normalizer(params[0]), params[1], obs[None])
        return nets.parametric_action_distribution.mode(logits)[0], memory

    return act


def _preprocess(run_cfg: RunConfig):
    if run_cfg.ppo.normalize_observations:
        return running_statistics.normalize
    return brax_types.identity_observation_preprocessor


def policy_arrays(run_cfg: RunConfig, params):
    """(weights, biases, obs_mean, obs_std) of brax's (normalizer, policy, ...) params as
    numpy, the layout of `policy_io.NumpyPolicy` (obs_mean and obs_std None when the run
    does not normalise observations)."""
    normalizer, policy = _policy_normalizer(params[0]), params[1]
    layers = policy["params"]
    names = sorted(layers, key=lambda n: int(n.split("_")[-1]))
    weights = [np.asarray(layers[n]["kernel"]) for n in names]
    biases = [np.asarray(layers[n]["bias"]) for n in names]
    mean = std = None
    if run_cfg.ppo.normalize_observations:
        mean, std = np.asarray(normalizer.mean), np.asarray(normalizer.std)
    return weights, biases, mean, std


def export_policy(run_dir: str, run_cfg: RunConfig, params, step: int, versions: Dict[str, str]):
    """Writes policy.npz / policy.json / policy.onnx (each atomically) from brax's
    (normalizer, policy, value)."""
    weights, biases, mean, std = policy_arrays(run_cfg, params)
    env = run_cfg.env
    meta = {
        "observation_size": env.observation_size, "action_size": 1,
        "activation": "relu", "output": "tanh(loc); loc = first action_size outputs",
        "observation": {"mode": env.observation_mode, "force_limit_n": env.force_limit_n,
                        "torque_limit_nm": env.torque_limit_nm,
                        "layout": list(env.observation_layout),
                        "history_length": (env.history_length
                                           if env.observation_mode == "history" else 0),
                        "path_preview_steps": env.path_preview_steps,
                        "sensor_delay_input": env.observe_sensor_delay,
                        "max_sensor_delay_steps": MAX_SENSOR_DELAY_STEPS,
                        "clip": [-1.0, 1.0]},
        "action": {"dz_max_m": env.dz_max_m, "meaning": "dz = action * dz_max_m added to the "
                   "tool's normal coordinate (along the tool axis, + presses) every control "
                   "period", "control_period_s": env.control_period_s},
        "env_config": to_jsonable(env), "ppo_config": to_jsonable(run_cfg.ppo),
        "trained_env_steps": int(step), "versions": versions,
    }
    paths = policy_io.save(run_dir, weights, biases, mean, std, meta)
    policy_io.save_onnx(policy_io.load(paths[0]), os.path.join(run_dir, "policy.onnx"))
    return paths


def brax_params_from_export(policy):
    """brax's (normalizer, policy) params rebuilt from an exported `NumpyPolicy`."""
    layers = {f"hidden_{i}": {"kernel": jnp.asarray(w, jnp.float32),
                              "bias": jnp.asarray(b, jnp.float32)}
              for i, (w, b) in enumerate(zip(policy.weights, policy.biases))}
    n = policy.observation_size
    mean = policy.obs_mean if policy.obs_mean is not None else [0.0] * n
    std = policy.obs_std if policy.obs_std is not None else [1.0] * n
    normalizer = running_statistics.RunningStatisticsState(
        count=jnp.ones(()), mean=jnp.asarray(mean, jnp.float32),
        summed_variance=jnp.zeros(n), std=jnp.asarray(std, jnp.float32))
    return normalizer, {"params": layers}
