"""Training with brax's PPO on the batched MJX cell: the host-side, impure part of a run.

`run(cfg, run_dir)` trains, checkpoints at every evaluation with its validation metric
(orbax's `CheckpointManager`, `grind_mjx.checkpoints`), exports the best checkpoint by that
metric (`policy.npz` + `policy.json` + `policy.onnx`), evaluates it against no control and the
PI baseline on held-out episodes in MJX (`summary.json`) and draws the run's figures.
`run(..., resume=True)` continues a run from its newest complete checkpoint; the best one is
still found among all of them, those written before the resume included.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import os
import time
from typing import Any, Callable, Dict, Sequence

import jax
import jax.numpy as jnp
import numpy as np

# grind_mjx.env first: it imports MJX quietly, before brax does.
from grind_mjx.env import GrindEnv, make_closed_loop_rollout, wrap_for_training

from brax.training.agents.ppo import networks as ppo_networks  # noqa: E402
from brax.training.agents.ppo import train as ppo_train  # noqa: E402

from grind_mjx import control, controllers, distributed, episodes, metrics, policy_io  # noqa: E402
from grind_mjx.batching import pad_batch  # noqa: E402
from grind_mjx.cell import Cell  # noqa: E402
from grind_mjx.checkpoints import VALIDATION_METRIC, RunCheckpoints  # noqa: E402
from grind_mjx.config import (MAX_SENSOR_DELAY_STEPS, from_jsonable, to_jsonable,  # noqa: E402
                             with_paths_relative_to)
from grind_mjx.controllers import CONTROLLERS  # noqa: E402
from grind_mjx.train_config import RunConfig  # noqa: E402

RESUME_SAFE_FIELDS = ("ppo.num_timesteps",)
"""Config fields a resume may change (to extend a run); every other one is the saved run's."""


REFUSED = "the run directory or config was refused"
"""What the other processes of a multi-process run are told when one refuses to start."""


class RunDirError(ValueError):
    """A run directory cannot be used as asked (exists, missing, corrupt); nothing was written."""


# ---------------------------------------------------------------------------------------------
# NETWORKS AND POLICIES


def network_factory(cfg: RunConfig):
    """brax's PPO networks with the paper's widths and ReLU, tanh-normal (softplus scale).

    Under `ppo.privileged_critic` the value network reads the observation's
    "privileged_state" (`env.PrivilegedCriticWrapper`); the policy always reads "state", the
    observation a real cell has (brax picks the key only when the observation is a dict)."""
    return functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(cfg.ppo.policy_hidden_sizes),
        value_hidden_layer_sizes=tuple(cfg.ppo.value_hidden_sizes),
        activation=jax.nn.relu, policy_obs_key="state",
        value_obs_key="privileged_state" if cfg.ppo.privileged_critic else "state")


def _policy_normalizer(normalizer):
    """The policy's part of brax's observation statistics: under a privileged critic brax
    keeps them per observation key, and the policy's are those of "state"."""
    if isinstance(normalizer.mean, dict):
        from brax.training.networks import normalizer_select

        return normalizer_select(normalizer, "state")
    return normalizer


def deterministic_act(cfg: RunConfig, env_cfg=None):
    """`act(obs, memory, params)` for `make_closed_loop_rollout`: brax's policy at its mode."""
    env_cfg = env_cfg or cfg.env
    nets = network_factory(cfg)(env_cfg.observation_size, 1,
                                preprocess_observations_fn=_preprocess(cfg))

    def act(obs, memory, params):
        # params[0]: the statistics of a training run (per key under a privileged critic) or
        # of an export (the policy's own); either way the policy normalises with its own.
        logits = nets.policy_network.apply(_policy_normalizer(params[0]), params[1], obs[None])
        return nets.parametric_action_distribution.mode(logits)[0], memory

    return act


def _preprocess(cfg: RunConfig):
    from brax.training.acme import running_statistics

    if cfg.ppo.normalize_observations:
        return running_statistics.normalize
    from brax.training import types

    return types.identity_observation_preprocessor


def export_policy(run_dir: str, cfg: RunConfig, params, step: int, versions: Dict[str, str]):
    """Writes policy.npz / policy.json / policy.onnx (each atomically) from brax's
    (normalizer, policy, value)."""
    normalizer, policy = _policy_normalizer(params[0]), params[1]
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
        "env_config": to_jsonable(env), "ppo_config": to_jsonable(cfg.ppo),
        "trained_env_steps": int(step), "versions": versions,
    }
    paths = policy_io.save(run_dir, weights, biases, mean, std, meta)
    policy_io.save_onnx(policy_io.load(paths[0]), os.path.join(run_dir, "policy.onnx"))
    return paths


# ---------------------------------------------------------------------------------------------
# HELD-OUT EVALUATION IN MJX


def stacked_episodes(cell: Cell, count: int, stream: str, seed: int, part: str | None = None):
    """(E,) EpisodeParams (float32 arrays, part indices int32) of one named stream
    (`grind_mjx.episodes`), on one part of the cell if `part` names it."""
    drawn = [control.as_params(p, np, np.float32)
             for p in episodes.episode_set(cell, count, stream, seed, part)]
    return jax.tree_util.tree_map(lambda *x: np.stack(x), *drawn)


def combined_act(act_ppo, env_cfg, gains: controllers.PIGains):
    """One `act` for all of `CONTROLLERS`: the per-episode choice is an index into them, the
    shared argument the PPO parameters.

    All of them are computed and one is selected, so a single compiled rollout serves every
    controller, even mixed in one batch (each MJX compile costs tens of seconds on a CPU).
    """

    def act(obs, memory, index, ppo_params):
        options = {
            "none": controllers.none_act(obs, memory, env_cfg, jnp),
            "pi": controllers.pi_act(obs, memory, env_cfg, gains, jnp),
            "scheduled_pi": controllers.scheduled_pi_act(obs, memory, env_cfg, jnp),
            "ppo": (act_ppo(obs, memory, ppo_params)[0], memory),
        }
        chosen = [index == i for i in range(len(CONTROLLERS))]
        action = jnp.select(chosen, [options[c][0] for c in CONTROLLERS])
        return action, jnp.select(chosen, [options[c][1] for c in CONTROLLERS])

    return act


def _canonical(params):
    """The policy parameters as a tuple of uncommitted arrays with strong dtypes. During
    training brax hands them over as jax arrays committed to a device, after a checkpoint
    load they are numpy arrays in a list, and the normaliser's epsilon may be a Python float:
    without this each form would compile its own copy of a rollout (about 50 s each on 2
    cores)."""
    def one(x):
        host = np.asarray(x)
        return jnp.array(host, dtype=host.dtype)

    return tuple(jax.tree_util.tree_map(one, tuple(params)))


class Evaluator:
    """Closed-loop MJX rollouts of fixed episodes: one compiled program for every workpiece
    and every controller.

    The same program serves the evaluations during training (PPO only, on a validation set)
    and the final comparison of every controller (on a held-out test set) on every part, so
    the rollout is compiled once per run. Its batch is `ppo.num_eval_envs` episodes: the
    requests of one call (several parts, several controllers) are packed into batches of
    that width, the last one padded.
    """

    def __init__(self, env: GrindEnv, cfg: RunConfig,
                 gains: controllers.PIGains = controllers.PIGains()):
        self.env, self.cfg = env, cfg
        self.workpieces = tuple(cfg.ppo.workpieces)
        self.rollout = make_closed_loop_rollout(
            env, combined_act(deterministic_act(cfg), env.cfg, gains))
        self.width = cfg.ppo.num_eval_envs  # episodes per rollout call
        self.validation_count = self.width // len(self.workpieces)  # per workpiece

    def run(self, requests: Sequence[tuple], policy_params):
        """Each request `(workpiece, controller, count, stream)`: one controller on the first
        `count` episodes of a named stream (`grind_mjx.episodes`) of one part, seeded by the
        run's seed. Returns one `(metrics, (count, T) traces)` per request.

        Every request of a stream meets the same episodes with the same sensor noise, so the
        controllers are compared on equal terms.
        """
        env, seed, width = self.env, self.cfg.ppo.seed, self.width
        policy_params = _canonical(policy_params)
        batches, spans = [], []
        for workpiece, controller, count, stream in requests:
            params = stacked_episodes(env.cell, count, stream, seed, workpiece)
            keys = np.asarray(jax.random.split(jax.random.PRNGKey(seed), count))  # noise
            choice = np.full((count,), CONTROLLERS.index(controller), np.int32)
            start = spans[-1][1] if spans else 0
            spans.append((start, start + count))
            batches.append((params, keys, choice))
        params, keys, choice = jax.tree_util.tree_map(lambda *x: np.concatenate(x), *batches)
        total = spans[-1][1]
        padded = -(-total // width) * width
        params, keys, choice = jax.tree_util.tree_map(  # whole batches
            lambda x: pad_batch(x, padded), (params, keys, choice))
        parts = [self.rollout(jax.tree_util.tree_map(lambda x: x[i:i + width], params),
                              keys[i:i + width], choice[i:i + width], policy_params)
                 for i in range(0, padded, width)]
        trace_all = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}
        out = []
        for (lo, hi) in spans:
            trace = {k: v[lo:hi] for k, v in trace_all.items()}
            force = metrics.mask_after_termination(trace["normal_force_n"], trace["done"])
            result = metrics.episode_metrics(force, params.target_force_n[lo:hi],
                                             env.cfg.control_period_s, self.cfg.ppo.settle_s,
                                             self.cfg.ppo.band_n)
            result["episode_reward"] = float(np.mean(np.sum(
                metrics.mask_after_termination(trace["reward"], trace["done"], 0.0), axis=1)))
            out.append((result, trace))
        return out

    def validation(self, policy_params) -> Dict[str, float]:
        """PPO on the validation episodes of every workpiece: mean reward and error."""
        runs = [r for r, _ in self.run([(w, "ppo", self.validation_count, "validation")
                                        for w in self.workpieces], policy_params)]
        out = {k: float(np.mean([r[k] for r in runs])) for k in ("episode_reward", "mean_abs_err_n")}
        out.update({f"{w}/mean_abs_err_n": r["mean_abs_err_n"]
                    for w, r in zip(self.workpieces, runs)})
        return out

    def compare(self, policy_params):
        """Every controller on the held-out summary episodes: (metrics, traces) per workpiece."""
        requests = [(w, c, self.cfg.ppo.summary_episodes, "summary")
                    for w in self.workpieces for c in CONTROLLERS]
        results, traces = {}, {}
        for (w, c, _, _), (result, trace) in zip(requests, self.run(requests, policy_params)):
            results.setdefault(w, {})[c] = result
            traces.setdefault(w, {})[c] = trace
        return results, traces


class FirstBesideTraining:
    """`fn` whose first call runs on a worker thread, beside the training thread, and whose
    later calls run in line, each after the first has finished.

    A run wraps its evaluation in it. On a CPU the first evaluation compiles its rollout
    (about 40 s cold on 2 cores): run in line, before brax compiles the training program, the
    two compiles followed each other; on the worker they overlap. Later evaluations run in
    line: beside training they would only queue behind its epochs on the same devices, and
    report late. The first call's exception is raised in the training thread by the next call
    or by `wait`.
    """

    def __init__(self, fn: Callable):
        from concurrent.futures import ThreadPoolExecutor

        self._fn = fn
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="grind-mjx-eval")
        self._first = None

    def __call__(self, *args) -> None:
        if self._first is None:
            self._first = self._pool.submit(self._fn, *args)
        else:
            self.wait()
            self._fn(*args)

    def wait(self) -> None:
        """Waits for the first call; raises its failure."""
        if self._first is not None:
            self._first.result()

    def close(self) -> None:
        """Waits for the first call if it is running (idempotent); raises nothing."""
        self._pool.shutdown(wait=True, cancel_futures=True)


# ---------------------------------------------------------------------------------------------
# RUN DIRECTORY


def prepare_run_dir(run_dir: str, cfg: RunConfig, resume: bool, given_fields=()):
    """Checks the directory before anything compiles. Returns (cfg, (step, params) or None).

    On a resume the saved config is used. `given_fields` are the dotted names
    ("ppo.num_timesteps") the user set in `cfg`: on a resume they may only be
    `RESUME_SAFE_FIELDS`, whose values are then taken from `cfg`; any other raises RunDirError
    naming it.
    """
    config_path = os.path.join(run_dir, "config.json")
    if not resume:
        if os.path.exists(run_dir) and os.listdir(run_dir):
            raise RunDirError(f"--run-dir {run_dir!r} exists and is not empty; choose a new "
                              f"directory or continue it with --resume {run_dir}")
        return cfg, None
    unsafe = sorted(set(given_fields) - set(RESUME_SAFE_FIELDS))
    if unsafe:
        raise RunDirError(
            f"--resume continues the run with its saved config; "
            f"{', '.join('--' + n for n in unsafe)} would change it. Only "
            f"{', '.join('--' + n for n in RESUME_SAFE_FIELDS)} may be given with --resume "
            f"(to extend the run); start a new run to change anything else")
    if not os.path.isdir(run_dir):
        raise RunDirError(f"--resume: no run directory {run_dir!r}")
    try:
        with open(config_path) as f:
            saved = json.load(f)
        saved_cfg = RunConfig(env=from_jsonable(type(cfg.env), saved["config"]["env"]),
                              ppo=from_jsonable(type(cfg.ppo), saved["config"]["ppo"]))
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise RunDirError(f"--resume: {config_path!r} is missing or corrupt ({exc})") from None
    saved_cfg = dataclasses.replace(saved_cfg, env=with_paths_relative_to(saved_cfg.env, run_dir))
    for name in given_fields:  # only safe ones are left
        section, field = name.split(".", 1)
        saved_cfg = dataclasses.replace(saved_cfg, **{section: dataclasses.replace(
            getattr(saved_cfg, section), **{field: getattr(getattr(cfg, section), field)})})
    cfg = saved_cfg
    try:
        ckpts = RunCheckpoints(run_dir, create=False)
        step = ckpts.latest_step()
        params = None if step is None else ckpts.load(step)
        ckpts.close()
    except Exception as exc:  # noqa: BLE001 - any unreadable checkpoint is the same user error
        raise RunDirError(f"--resume: the checkpoints in {run_dir!r} are unreadable "
                          f"({exc})") from None
    if step is None:
        raise RunDirError(f"--resume: {run_dir!r} holds no complete checkpoint yet; start it anew")
    return cfg, (step, params)


PART_FILE_STEM = "part"
"""A run keeps its copy of the user's height map as part.npy or part.png."""


def stage_part_file(cfg: RunConfig, run_dir: str) -> RunConfig:
    """Copies the user's height map (if the run trains on one) into `run_dir` and returns the
    config that names the copy relative to the run directory, as config.json and policy.json
    store it: the run and its policy stay evaluable after they are moved, and the original
    file may change or go. The copy is written atomically."""
    path = cfg.env.heightmap.path
    if "heightmap" not in cfg.ppo.workpieces or not path:
        return cfg
    name = PART_FILE_STEM + os.path.splitext(path)[1].lower()
    dest = os.path.join(run_dir, name)
    if os.path.abspath(path) != os.path.abspath(dest):  # a resume already reads the copy
        with open(path, "rb") as src:
            data = src.read()
        policy_io.atomic_write(dest, lambda f: f.write(data))
    heightmap = dataclasses.replace(cfg.env.heightmap, path=name)
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, heightmap=heightmap))


def versions() -> Dict[str, str]:
    from importlib import metadata

    return {p: metadata.version(p) for p in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax",
                                             "optax", "flax", "orbax-checkpoint", "numpy")}


def write_json(path: str, data: Any) -> None:
    """Writes JSON atomically (temporary file + rename)."""
    policy_io.atomic_write(path, lambda f: f.write(json.dumps(data, indent=2).encode()))


# ---------------------------------------------------------------------------------------------
# PROGRESS


class Progress:
    """One line per evaluation, progress.csv and TensorBoard events.

    Columns: the step; "reached_s", when training reached it, and "elapsed_s", when its
    evaluation was known (seconds since this process started training; the first evaluation
    runs beside training, `FirstBesideTraining`, so it is known later); the ETA and the steps/s,
    from the reached times; the validation's mean episode reward and mean |F - F_target| (N),
    overall and per workpiece.
    """

    FIELDS = ("step", "reached_s", "elapsed_s", "eta_s", "steps_per_s", "eval_episode_reward",
              "eval_mean_abs_force_error_n")

    def __init__(self, run_dir: str, total_steps: int, step_offset: int, episode_steps: int,
                 workpieces, log: Callable[[str], None]):
        from tensorboardX import SummaryWriter

        self.total, self.offset, self.episode_steps, self.log = (total_steps, step_offset,
                                                                 episode_steps, log)
        self.start = time.time()
        self.csv_path = os.path.join(run_dir, "progress.csv")
        self.workpieces = tuple(workpieces)
        header = self.FIELDS + tuple(f"eval_{w}_mean_abs_force_error_n" for w in self.workpieces)
        resumed = os.path.exists(self.csv_path)
        if resumed:  # keep the file's own columns (an older version's lack "reached_s")
            with open(self.csv_path, newline="") as f:
                header = tuple(next(csv.reader(f), header))
        self._csv = open(self.csv_path, "a", newline="")
        self._writer = csv.DictWriter(self._csv, header, extrasaction="ignore")
        if not resumed:
            self._writer.writeheader()
        self.tb = SummaryWriter(os.path.join(run_dir, "tensorboard"))
        self._first = None
        self.last_step = step_offset

    def record(self, step: int, evaluation: Dict[str, float], reached_unix: float) -> None:
        """Logs one evaluation (see `Evaluator`) at brax's `step` of this (resumed) training;
        `reached_unix` is when training reached `step` (time.time())."""
        step_global = self.offset + int(step)
        self.last_step = max(self.last_step, step_global)
        now, reached = time.time() - self.start, reached_unix - self.start
        if self._first is None:
            self._first = (step, reached)
        done = step - self._first[0]
        rate = done / max(reached - self._first[1], 1e-9) if done else 0.0
        eta = max(self.total - step_global, 0) / rate if rate else float("nan")
        reward, err = evaluation["episode_reward"], evaluation["mean_abs_err_n"]
        row = {"step": step_global, "reached_s": round(reached, 1), "elapsed_s": round(now, 1),
               "eta_s": round(eta, 1), "steps_per_s": round(rate, 1),
               "eval_episode_reward": reward, "eval_mean_abs_force_error_n": err}
        row.update({f"eval_{w}_mean_abs_force_error_n": evaluation[f"{w}/mean_abs_err_n"]
                    for w in self.workpieces})
        self._writer.writerow(row)
        self._csv.flush()
        for name, value in evaluation.items():
            self.tb.add_scalar(f"eval/{name}", float(value), step_global)
        self.tb.flush()
        self.log(f"step {step_global:>9,d}/{self.total:,d}  {now:6.0f}s  eta {eta:6.0f}s  "
                 f"{rate:7,.0f} steps/s  eval reward {reward:8.2f}  mean|F-Ft| {err:6.3f} N")

    def close(self):
        self._csv.close()
        self.tb.close()


# ---------------------------------------------------------------------------------------------
# THE RUN


def build_env(cfg: RunConfig) -> GrindEnv:
    """The one environment of a run: every workpiece of `ppo.workpieces` in one cell, each
    episode's part drawn in proportion to `ppo.part_weights`."""
    weights = cfg.ppo.part_weights or None
    return GrindEnv(Cell.build(cfg.env.workpiece, cfg.env, parts=cfg.ppo.workpieces,
                               weights=weights))


def run(cfg: RunConfig, run_dir: str, resume: bool = False,
        log: Callable[[str], None] = print, plots: bool = True,
        given_fields: Sequence[str] = ()) -> Dict[str, Any] | None:
    """Trains (or resumes) a run in `run_dir`; returns the summary dict.

    `given_fields`: the dotted config fields the user set in `cfg` (see `prepare_run_dir`);
    with a resume only `RESUME_SAFE_FIELDS` are accepted.

    In a multi-process run (`grind_mjx.distributed`) every process calls this; process 0
    alone checks and writes `run_dir` and returns the summary, the others train beside it
    and return None. A resume reads the same checkpoint in every process, so `run_dir` must
    be on a filesystem they share.
    """
    run_dir = os.path.abspath(run_dir)  # orbax wants absolute checkpoint paths
    device_count = jax.device_count()  # every process's devices: brax pmaps over all of them
    primary = distributed.is_primary()
    try:
        if primary or resume:
            cfg, restored = prepare_run_dir(run_dir, cfg, resume, given_fields)
        else:
            restored = None
        cfg.validate(device_count)
        env = build_env(cfg)  # validates workpieces and paths before anything compiles
    except ValueError:
        distributed.agree(False, REFUSED)
        raise
    distributed.agree(True, REFUSED)
    start_step, restore_params = (restored if restored else (0, None))
    remaining = cfg.ppo.num_timesteps - start_step
    if remaining <= 0:
        raise RunDirError(f"--resume: {run_dir!r} already reached {start_step} of "
                          f"{cfg.ppo.num_timesteps} steps; extend it with --ppo.num_timesteps")
    vers = versions()
    p = cfg.ppo
    num_evals = max(2, int(round(p.num_evals * remaining / p.num_timesteps)))
    factory = network_factory(cfg)
    if primary:
        os.makedirs(run_dir, exist_ok=True)
        saved_cfg = stage_part_file(cfg, run_dir)  # what config.json and policy.json record
        write_json(os.path.join(run_dir, "config.json"),
                   {"config": {"env": to_jsonable(saved_cfg.env),
                               "ppo": to_jsonable(saved_cfg.ppo)},
                    "versions": vers, "devices": device_count,
                    "processes": jax.process_count()})
        ckpts = RunCheckpoints(run_dir, solo=True)
        progress = Progress(run_dir, p.num_timesteps, start_step, cfg.env.episode_steps,
                            p.workpieces, log)
        evaluator = Evaluator(env, cfg)

    def validate_and_save(step, params, reached_unix):
        evaluation = evaluator.validation(params[:2])
        ckpts.save(start_step + int(step), params,
                   {VALIDATION_METRIC: evaluation["episode_reward"],
                    "eval_mean_abs_force_error_n": evaluation["mean_abs_err_n"]})
        progress.record(step, evaluation, reached_unix)

    def params_fn(step, make_policy, params):
        if not primary:  # brax calls this in every process before training, in 0 after
            return
        reached, host = time.time(), jax.device_get(params)  # a copy: brax reuses the buffers
        evaluate(step, host, reached)

    if primary:
        log(f"training on {list(p.workpieces)} with {p.num_envs} envs on {device_count} device(s) "
            f"in {jax.process_count()} process(es); {remaining:,d} steps; the first line comes "
            "after compiling (minutes on a CPU)")
    evaluate = FirstBesideTraining(validate_and_save)
    t0 = time.time()
    try:
        ppo_train.train(
            environment=env, num_timesteps=remaining,
            wrap_env_fn=functools.partial(wrap_for_training,
                                          privileged_critic=p.privileged_critic),
            episode_length=cfg.env.episode_steps, num_envs=p.num_envs,
            learning_rate=p.learning_rate, learning_rate_schedule=p.learning_rate_schedule.upper(),
            desired_kl=p.desired_kl, entropy_cost=p.entropy_cost, discounting=p.discounting,
            unroll_length=p.unroll_length, batch_size=p.batch_size,
            num_minibatches=p.num_minibatches, num_updates_per_batch=p.num_updates_per_batch,
            normalize_observations=p.normalize_observations, reward_scaling=p.reward_scaling,
            clipping_epsilon=p.clipping_epsilon, gae_lambda=p.gae_lambda,
            max_grad_norm=p.max_grad_norm, network_factory=factory, seed=p.seed + start_step,
            num_evals=num_evals, run_evals=False, policy_params_fn=params_fn,
            restore_params=restore_params)
        evaluate.wait()  # when brax ran no evaluation after the first
    finally:
        evaluate.close()
    train_s = time.time() - t0
    if not primary:
        return None
    progress.close()
    # The best by validation reward among every complete checkpoint of the run, those of
    # earlier (killed) processes included: PPO with a constant step size can fall back late.
    best_step = ckpts.best_step()
    best = ckpts.load(best_step)
    best_reward = ckpts.metrics(best_step)[VALIDATION_METRIC]
    ckpts.close()
    export_policy(run_dir, saved_cfg, best, best_step, vers)
    results, traces = evaluator.compare(best[:2])
    summary = {**results, "train_wall_s": train_s,
               "trained_env_steps": progress.last_step,
               "requested_env_steps": p.num_timesteps,
               "exported_checkpoint_step": best_step,
               "best_validation_episode_reward": best_reward,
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

