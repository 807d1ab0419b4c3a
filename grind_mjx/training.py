"""Training with brax's PPO on the batched MJX cell: the host-side, impure part of a run.

`run(cfg, run_dir)` trains, checkpoints at every evaluation (orbax, through brax's PPO
checkpoint helper), keeps the best evaluated parameters, exports them (`policy.npz` +
`policy.json`), evaluates them against no control and the PI baseline on held-out episodes in
MJX (`summary.json`) and draws the run's figures. `run(..., resume=True)` continues a run from
its newest checkpoint.
"""

from __future__ import annotations

import csv
import functools
import json
import os
import time
from typing import Any, Callable, Dict

import jax
import jax.numpy as jnp
import numpy as np
from brax.training.agents.ppo import checkpoint as ppo_checkpoint
from brax.training.agents.ppo import networks as ppo_networks
from brax.training.agents.ppo import train as ppo_train

from grind_mjx import controllers, metrics, policy_io
from grind_mjx.cell import Cell
from grind_mjx.config import from_jsonable, to_jsonable
from grind_mjx.env import GrindEnv, MixedWorkpieceEnv, make_closed_loop_rollout, wrap_for_training
from grind_mjx.train_config import RunConfig

CHECKPOINT_DIR = "checkpoints"
HELD_OUT_SEED_OFFSET = 1_000_003
"""Summary (test) episodes are drawn from seed + this, never from the training stream."""
VALIDATION_SEED_OFFSET = 2_000_003
"""Episodes of the evaluations during training, which pick the exported checkpoint."""


class RunDirError(ValueError):
    """A run directory cannot be used as asked (exists, missing, corrupt); nothing was written."""


# ---------------------------------------------------------------------------------------------
# NETWORKS AND POLICIES


def network_factory(cfg: RunConfig):
    """brax's PPO networks with the paper's widths and ReLU, tanh-normal (softplus scale)."""
    return functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(cfg.ppo.policy_hidden_sizes),
        value_hidden_layer_sizes=tuple(cfg.ppo.value_hidden_sizes),
        activation=jax.nn.relu)


def deterministic_act(cfg: RunConfig, env_cfg=None):
    """`act(obs, memory, params)` for `make_closed_loop_rollout`: brax's policy at its mode."""
    env_cfg = env_cfg or cfg.env
    nets = network_factory(cfg)(env_cfg.observation_size, 1,
                                preprocess_observations_fn=_preprocess(cfg))

    def act(obs, memory, params):
        logits = nets.policy_network.apply(params[0], params[1], obs[None])
        return nets.parametric_action_distribution.mode(logits)[0], memory

    return act


def _preprocess(cfg: RunConfig):
    from brax.training.acme import running_statistics

    if cfg.ppo.normalize_observations:
        return running_statistics.normalize
    from brax.training import types

    return types.identity_observation_preprocessor


def export_policy(run_dir: str, cfg: RunConfig, params, step: int, versions: Dict[str, str]):
    """Writes policy.npz / policy.json (atomically) from brax's (normalizer, policy, value)."""
    normalizer, policy = params[0], params[1]
    layers = policy["params"]
    names = sorted(layers, key=lambda n: int(n.split("_")[-1]))
    weights = [np.asarray(layers[n]["kernel"]) for n in names]
    biases = [np.asarray(layers[n]["bias"]) for n in names]
    mean = std = None
    if cfg.ppo.normalize_observations:
        mean, std = np.asarray(normalizer.mean), np.asarray(normalizer.std)
    env = cfg.env
    meta = {
        "observation_size": env.observation_size, "action_size": 1,
        "activation": "relu", "output": "tanh(loc); loc = first action_size outputs",
        "observation": {"mode": env.observation_mode, "force_limit_n": env.force_limit_n,
                        "torque_limit_nm": env.torque_limit_nm,
                        "layout": ["Fx/F_max", "Fy/F_max", "Fz/F_max", "Tx/T_max", "Ty/T_max",
                                   "Tz/T_max"] + (["F_target/F_max", "previous action"]
                                                  if env.observation_mode == "extended" else []),
                        "clip": [-1.0, 1.0]},
        "action": {"dz_max_m": env.dz_max_m, "meaning": "dz = action * dz_max_m added to the "
                   "tool's normal coordinate (along the tool axis, + presses) every control "
                   "period", "control_period_s": env.control_period_s},
        "env_config": to_jsonable(env), "ppo_config": to_jsonable(cfg.ppo),
        "trained_env_steps": int(step), "versions": versions,
    }
    return policy_io.save(run_dir, weights, biases, mean, std, meta)


# ---------------------------------------------------------------------------------------------
# HELD-OUT EVALUATION IN MJX


def held_out_params(cell: Cell, episodes: int, seed: int):
    """(E,) EpisodeParams drawn with numpy, the same for every controller."""
    from grind_mjx.api import episode_set

    drawn = episode_set(cell.cfg, episodes, seed)
    return jax.tree_util.tree_map(lambda *x: np.asarray(np.stack(x), np.float32), *drawn)


CONTROLLERS = ("ppo", "none", "pi")


def combined_act(act_ppo, env_cfg, gains: controllers.PIGains):
    """One `act` for all of `CONTROLLERS`: the per-episode choice is an index into them, the
    shared argument the PPO parameters.

    All three are computed and one is selected, so a single compiled rollout serves every
    controller, even mixed in one batch (each MJX compile costs tens of seconds on a CPU).
    """

    def act(obs, memory, index, ppo_params):
        a_ppo, _ = act_ppo(obs, memory, ppo_params)
        a_none, _ = controllers.none_act(obs, memory, env_cfg, jnp)
        a_pi, mem_pi = controllers.pi_act(obs, memory, env_cfg, gains, jnp)
        action = jnp.select([index == 0, index == 1], [a_ppo, a_none], a_pi)
        return action, jnp.where(index == 2, mem_pi, memory)

    return act


class Evaluator:
    """Closed-loop MJX rollouts of fixed episodes, one compiled program per workpiece.

    The same programs serve the evaluations during training (PPO only, on a validation set)
    and the final comparison of every controller (on a held-out test set), so each workpiece's
    rollout is compiled once per run.
    """

    def __init__(self, envs: Dict[str, GrindEnv], cfg: RunConfig,
                 gains: controllers.PIGains = controllers.PIGains()):
        self.envs, self.cfg = envs, cfg
        act = deterministic_act(cfg)
        self.rollouts = {w: make_closed_loop_rollout(e, combined_act(act, e.cfg, gains))
                         for w, e in envs.items()}

    def run(self, workpiece: str, controller: str, policy_params, episodes: int, seed: int):
        env = self.envs[workpiece]
        params = held_out_params(env.cell, episodes, seed)
        keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
        index = jnp.full((episodes,), CONTROLLERS.index(controller), jnp.int32)
        trace = self.rollouts[workpiece](params, keys, index, policy_params)
        trace = {k: np.asarray(v) for k, v in trace.items()}
        force = mask_after_termination(trace["normal_force_n"], trace["done"])
        result = metrics.episode_metrics(force, params.target_force_n, env.cfg.control_period_s,
                                         self.cfg.ppo.settle_s, self.cfg.ppo.band_n)
        result["episode_reward"] = float(np.mean(np.sum(
            np.where(np.cumsum(trace["done"], axis=1) - trace["done"] > 0, 0.0, trace["reward"]),
            axis=1)))
        return result, trace

    def validation(self, policy_params) -> Dict[str, float]:
        """PPO on the validation episodes of every workpiece: mean reward and error."""
        per = self.cfg.ppo.num_eval_envs // len(self.envs)
        runs = [self.run(w, "ppo", policy_params, per, self.cfg.ppo.seed + VALIDATION_SEED_OFFSET)[0]
                for w in self.envs]
        out = {k: float(np.mean([r[k] for r in runs])) for k in ("episode_reward", "mean_abs_err_n")}
        out.update({f"{w}/mean_abs_err_n": r["mean_abs_err_n"] for w, r in zip(self.envs, runs)})
        return out

    def compare(self, policy_params, seed: int):
        """Every controller on the held-out test episodes: (metrics, traces) per workpiece."""
        results, traces = {}, {}
        for w in self.envs:
            results[w], traces[w] = {}, {}
            for ctrl in CONTROLLERS:
                results[w][ctrl], traces[w][ctrl] = self.run(
                    w, ctrl, policy_params, self.cfg.ppo.summary_episodes, seed)
        return results, traces


def mask_after_termination(force: np.ndarray, done: np.ndarray) -> np.ndarray:
    """(E, T) force with the steps after an episode's termination set to NaN."""
    ended = np.cumsum(done, axis=1) - done > 0
    return np.where(ended, np.nan, force)


# ---------------------------------------------------------------------------------------------
# RUN DIRECTORY


def prepare_run_dir(run_dir: str, cfg: RunConfig, resume: bool):
    """Checks the directory before anything compiles. Returns (cfg, checkpoint or None)."""
    config_path = os.path.join(run_dir, "config.json")
    if not resume:
        if os.path.exists(run_dir) and os.listdir(run_dir):
            raise RunDirError(f"--run-dir {run_dir!r} exists and is not empty; choose a new "
                              f"directory or continue it with --resume {run_dir}")
        return cfg, None
    if not os.path.isdir(run_dir):
        raise RunDirError(f"--resume: no run directory {run_dir!r}")
    try:
        with open(config_path) as f:
            saved = json.load(f)
        cfg = RunConfig(env=from_jsonable(type(cfg.env), saved["config"]["env"]),
                        ppo=from_jsonable(type(cfg.ppo), saved["config"]["ppo"]))
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise RunDirError(f"--resume: {config_path!r} is missing or corrupt ({exc})") from None
    step, path = newest_checkpoint(run_dir)
    if path is None:
        raise RunDirError(f"--resume: {run_dir!r} holds no checkpoint yet; start it anew")
    try:
        params = ppo_checkpoint.load(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable checkpoint is the same user error
        raise RunDirError(f"--resume: the newest checkpoint {path!r} is corrupt ({exc})") from None
    return cfg, (step, params)


def newest_checkpoint(run_dir: str):
    """(step, path) of the newest finished checkpoint, or (0, None)."""
    root = os.path.join(run_dir, CHECKPOINT_DIR)
    if not os.path.isdir(root):
        return 0, None
    steps = sorted(int(n) for n in os.listdir(root) if n.isdigit())
    if not steps:
        return 0, None
    return steps[-1], os.path.join(root, f"{steps[-1]:012d}")


def versions() -> Dict[str, str]:
    from importlib import metadata

    return {p: metadata.version(p) for p in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax",
                                             "optax", "flax", "orbax-checkpoint", "numpy")}


def write_json(path: str, data: Any) -> None:
    """Writes JSON atomically (temporary file + rename)."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------
# PROGRESS


class Progress:
    """One line per evaluation, progress.csv and TensorBoard events; keeps the best params."""

    FIELDS = ("step", "elapsed_s", "eta_s", "steps_per_s", "eval_episode_reward",
              "eval_mean_abs_force_error_n")

    def __init__(self, run_dir: str, total_steps: int, step_offset: int, episode_steps: int,
                 workpieces, log: Callable[[str], None]):
        from tensorboardX import SummaryWriter

        self.total, self.offset, self.episode_steps, self.log = (total_steps, step_offset,
                                                                 episode_steps, log)
        self.start = time.time()
        self.csv_path = os.path.join(run_dir, "progress.csv")
        new = not os.path.exists(self.csv_path)
        self._csv = open(self.csv_path, "a", newline="")
        self._writer = csv.writer(self._csv)
        self.workpieces = tuple(workpieces)
        if new:
            self._writer.writerow(self.FIELDS + tuple(f"eval_{w}_mean_abs_force_error_n"
                                                      for w in self.workpieces))
        self.tb = SummaryWriter(os.path.join(run_dir, "tensorboard"))
        self.best_reward, self.best_params, self.best_step = -np.inf, None, 0
        self._first = None

    def record(self, step: int, params, evaluation: Dict[str, float]) -> None:
        """Logs one evaluation (see `Evaluator`) and keeps `params` if they are the best."""
        step_global = self.offset + int(step)
        now = time.time() - self.start
        if self._first is None:
            self._first = (step, now)
        done = step - self._first[0]
        rate = done / max(now - self._first[1], 1e-9) if done else 0.0
        eta = (self.total - step_global) / rate if rate else float("nan")
        reward, err = evaluation["episode_reward"], evaluation["mean_abs_err_n"]
        self._writer.writerow((step_global, round(now, 1), round(eta, 1), round(rate, 1),
                               reward, err) + tuple(evaluation[f"{w}/mean_abs_err_n"]
                                                    for w in self.workpieces))
        self._csv.flush()
        for name, value in evaluation.items():
            self.tb.add_scalar(f"eval/{name}", float(value), step_global)
        self.tb.flush()
        self.log(f"step {step_global:>9,d}/{self.total:,d}  {now:6.0f}s  eta {eta:6.0f}s  "
                 f"{rate:7,.0f} steps/s  eval reward {reward:8.2f}  mean|F-Ft| {err:6.3f} N")
        if reward > self.best_reward:
            self.best_reward, self.best_step = reward, step_global
            self.best_params = jax.tree_util.tree_map(np.asarray, params)

    def close(self):
        self._csv.close()
        self.tb.close()


# ---------------------------------------------------------------------------------------------
# THE RUN


def build_envs(cfg: RunConfig) -> Dict[str, GrindEnv]:
    return {w: GrindEnv(Cell.build(w, cfg.env)) for w in cfg.ppo.workpieces}


def run(cfg: RunConfig, run_dir: str, resume: bool = False,
        log: Callable[[str], None] = print, plots: bool = True) -> Dict[str, Any]:
    """Trains (or resumes) a run in `run_dir`; returns the summary dict."""
    run_dir = os.path.abspath(run_dir)  # orbax wants absolute checkpoint paths
    device_count = jax.local_device_count()
    cfg, restored = prepare_run_dir(run_dir, cfg, resume)
    cfg.validate(device_count)
    envs = build_envs(cfg)  # validates workpieces and paths before anything compiles
    os.makedirs(os.path.join(run_dir, CHECKPOINT_DIR), exist_ok=True)
    vers = versions()
    if not resume:
        write_json(os.path.join(run_dir, "config.json"),
                   {"config": {"env": to_jsonable(cfg.env), "ppo": to_jsonable(cfg.ppo)},
                    "versions": vers, "devices": device_count})
    start_step, restore_params = (restored if restored else (0, None))
    remaining = cfg.ppo.num_timesteps - start_step
    if remaining <= 0:
        raise RunDirError(f"--resume: {run_dir!r} already reached {start_step} of "
                          f"{cfg.ppo.num_timesteps} steps")
    p = cfg.ppo
    num_evals = max(2, int(round(p.num_evals * remaining / p.num_timesteps)))
    progress = Progress(run_dir, p.num_timesteps, start_step, cfg.env.episode_steps,
                        p.workpieces, log)
    factory = network_factory(cfg)
    ckpt_config = ppo_checkpoint.network_config(cfg.env.observation_size, 1,
                                                p.normalize_observations, factory)

    evaluator = Evaluator(envs, cfg)

    def params_fn(step, make_policy, params):
        ppo_checkpoint.save(os.path.join(run_dir, CHECKPOINT_DIR), start_step + int(step),
                            params, ckpt_config)
        progress.record(step, params, evaluator.validation(params[:2]))

    env = MixedWorkpieceEnv(list(envs.values()))
    log(f"training on {list(envs)} with {p.num_envs} envs on {device_count} device(s); "
        f"{remaining:,d} steps; the first line comes after compiling (minutes on a CPU)")
    t0 = time.time()
    _, params, _ = ppo_train.train(
        environment=env, wrap_env_fn=wrap_for_training, num_timesteps=remaining,
        episode_length=cfg.env.episode_steps, num_envs=p.num_envs,
        learning_rate=p.learning_rate, entropy_cost=p.entropy_cost, discounting=p.discounting,
        unroll_length=p.unroll_length, batch_size=p.batch_size,
        num_minibatches=p.num_minibatches, num_updates_per_batch=p.num_updates_per_batch,
        normalize_observations=p.normalize_observations, reward_scaling=p.reward_scaling,
        clipping_epsilon=p.clipping_epsilon, gae_lambda=p.gae_lambda,
        max_grad_norm=p.max_grad_norm, network_factory=factory, seed=p.seed + start_step,
        num_evals=num_evals, run_evals=False, policy_params_fn=params_fn,
        restore_params=restore_params)
    train_s = time.time() - t0
    progress.close()
    best = progress.best_params if progress.best_params is not None else params
    export_policy(run_dir, cfg, best, progress.best_step, vers)
    results, traces = evaluator.compare(best[:2], p.seed + HELD_OUT_SEED_OFFSET)
    summary = {**results, "train_wall_s": train_s, "trained_env_steps": p.num_timesteps,
               "exported_checkpoint_step": progress.best_step,
               "best_validation_episode_reward": progress.best_reward,
               "quality_bar": quality_bar(results, p.band_n)}
    write_json(os.path.join(run_dir, "summary.json"), summary)
    if plots:
        from grind_mjx import plots as plotting

        plotting.reward_curve(progress.csv_path, os.path.join(run_dir, "reward_curve.png"))
        plotting.force_traces({w: {c: traces[w][c]["wrench"][0] for c in ("none", "ppo")}
                               for w in traces}, cfg.env.control_period_s,
                              os.path.join(run_dir, "force_traces.png"),
                              target_force_n=cfg.env.target_force_n)
    return summary


def quality_bar(results: Dict[str, Dict[str, Dict[str, float]]], band_n: float) -> Dict[str, Any]:
    """Per workpiece: PPO's mean |F - F_target| <= band and no control >= 5x worse."""
    out = {}
    for name, r in results.items():
        ppo, none = r["ppo"]["mean_abs_err_n"], r["none"]["mean_abs_err_n"]
        out[name] = {"ppo_mean_abs_err_n": ppo, "limit_n": band_n,
                     "none_over_ppo": none / max(ppo, 1e-12),
                     "met": bool(ppo <= band_n and none >= 5 * ppo)}
    return out

