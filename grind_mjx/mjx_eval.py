"""The MJX side of `evaluate.py`, run as a child process so the evaluation itself stays JAX-free.

    python -m grind_mjx.mjx_eval REQUEST.json RESULT.json

The request names the policy, the environment config, the episodes (EpisodeParams lists per
workpiece) and the sweep; the result holds, per workpiece, the MJX normal-force traces of each
controller on exactly those episodes (for the sim2sim gap), the sweep's traces (every
stiffness and every controller in one batched rollout, one compiled program per workpiece),
and the export check (numpy vs brax's JAX policy on the given observations).
"""

from __future__ import annotations

import json
import sys

import grind_mjx  # noqa: F401  (sets the XLA CPU flag before JAX is imported)


def brax_params_from_export(policy):
    """brax's (normalizer, policy) params rebuilt from an exported `NumpyPolicy`."""
    import jax.numpy as jnp
    from brax.training.acme import running_statistics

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


def main(request_path: str, result_path: str) -> int:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from grind_mjx import controllers, metrics, policy_io
    from grind_mjx.cell import Cell
    from grind_mjx.config import CellConfig, from_jsonable
    from grind_mjx.control import EpisodeParams
    from grind_mjx.env import GrindEnv, make_closed_loop_rollout
    from grind_mjx.train_config import PPOConfig, RunConfig
    from grind_mjx.controllers import CONTROLLERS
    from grind_mjx.training import combined_act, deterministic_act

    grind_mjx.enable_compilation_cache()
    with open(request_path) as f:
        req = json.load(f)
    policy = policy_io.load(req["policy"])
    env_cfg = from_jsonable(CellConfig, req["env_config"])
    ppo_cfg = from_jsonable(PPOConfig, policy.meta["ppo_config"])
    run_cfg = RunConfig(env=env_cfg, ppo=ppo_cfg)
    params = brax_params_from_export(policy)
    act_ppo = deterministic_act(run_cfg, env_cfg)
    gains = controllers.PIGains(**req["pi_gains"])
    result = {"workpieces": {}}

    obs = np.asarray(req["export_check_obs"], np.float32)
    jax_actions = jax.jit(jax.vmap(lambda o: act_ppo(o, jnp.zeros(1), params)[0]))(obs)
    result["export_check"] = {
        "max_abs_action_diff": float(np.max(np.abs(np.asarray(jax_actions)[:, 0]
                                                   - policy(obs)[:, 0]))),
        "observations": int(len(obs))}

    for wp, spec in req["workpieces"].items():
        env = GrindEnv(Cell.build(wp, env_cfg))
        rollout = make_closed_loop_rollout(env, combined_act(act_ppo, env.cfg, gains))
        batches = {"episodes": spec["episodes"], "sweep": spec.get("sweep", [])}
        # One batch holds every (episode, controller) pair: episodes then sweep, each repeated
        # for each controller, so the whole evaluation of a workpiece is one program call.
        rows = [(name, i, c) for name in ("episodes", "sweep")
                for i in range(len(batches[name])) for c in range(len(CONTROLLERS))]
        episode_params = [EpisodeParams(*batches[n][i]) for n, i, _ in rows]
        stacked = EpisodeParams(*(np.asarray([float(np.asarray(p[k]).reshape(-1)[0]) if k < 4
                                               else p[k] for p in episode_params], np.float32)
                                  for k in range(5)))
        choice = jnp.asarray([c for _, _, c in rows], jnp.int32)
        keys = jax.random.split(jax.random.PRNGKey(req["seed"]), len(rows))
        trace = rollout(stacked, keys, choice, params)
        force = metrics.mask_after_termination(trace["normal_force_n"], trace["done"])
        out = {"episodes": {c: [] for c in CONTROLLERS}, "sweep": {c: [] for c in CONTROLLERS}}
        for row, (name, i, c) in enumerate(rows):
            out[name][CONTROLLERS[c]].append(force[row].tolist())
        result["workpieces"][wp] = out
    with open(result_path, "w") as f:
        json.dump(result, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
