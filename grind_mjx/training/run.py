"""A training run, orchestrated: brax's PPO on the batched MJX cell (the host-side, impure
part of a run).

`run(run_cfg, run_dir)` trains, checkpoints at every evaluation with its validation metric
(`grind_mjx.training.checkpoints`), exports the best checkpoint by that metric (`policy.npz` +
`policy.json` + `policy.onnx`), evaluates it against no control and the PI baselines on
held-out episodes in MJX (`summary.json`) and draws the run's figures. `run(..., resume=True)`
continues a run from its newest complete checkpoint; the best one is still found among all of
them, those written before the resume included.
"""

from __future__ import annotations

import functools
import os
import time
from typing import Any, Callable, Dict, Sequence

import jax

# the MJX modules first: they import MJX quietly, before brax does
from grind_mjx.mjx.env import GrindEnv
from grind_mjx.mjx.wrappers import wrap_for_training

from brax.training.agents.ppo import train as ppo_train  # noqa: E402

from grind_mjx.task.overrides import to_jsonable  # noqa: E402
from grind_mjx.training import distributed  # noqa: E402
from grind_mjx.training.checkpoints import (VALIDATION_METRIC, RunCheckpoints,  # noqa: E402
                                           validation_metrics)
from grind_mjx.training.evaluator import Evaluator, depth_goals, quality_bar  # noqa: E402
from grind_mjx.training.policy import export_policy, network_factory  # noqa: E402
from grind_mjx.training.progress import FirstBesideTraining, Progress  # noqa: E402
from grind_mjx.training.replication import host_replication_check  # noqa: E402
from grind_mjx.training.run_config import RunConfig  # noqa: E402
from grind_mjx.training.run_dir import (RunDirError, prepare_run_dir, stage_user_files,  # noqa: E402
                                        versions, write_json)
from grind_mjx.twin.cell import Cell  # noqa: E402

REFUSED = "the run directory or config was refused"
"""What the other processes of a multi-process run are told when one refuses to start."""


def build_env(run_cfg: RunConfig) -> GrindEnv:
    """The one environment of a run: every workpiece of `ppo.workpieces` in one cell, each
    episode's part drawn in proportion to `ppo.part_weights`."""
    weights = run_cfg.ppo.part_weights or None
    return GrindEnv(Cell.build(cfg=run_cfg.env, parts=run_cfg.ppo.workpieces, weights=weights))


def run(run_cfg: RunConfig, run_dir: str, resume: bool = False,
        log: Callable[[str], None] = print, plots: bool = True,
        given_fields: Sequence[str] = ()) -> Dict[str, Any] | None:
    """Trains (or resumes) a run in `run_dir`; returns the summary dict.

    `given_fields`: the dotted config fields the user set in `run_cfg` (see `prepare_run_dir`);
    with a resume only `RESUME_SAFE_FIELDS` are accepted.

    In a multi-process run (`grind_mjx.training.distributed`) every process calls this; process 0
    alone checks and writes `run_dir` and returns the summary, the others train beside it
    and return None. A resume reads the same checkpoint in every process, so `run_dir` must
    be on a filesystem they share.
    """
    run_dir = os.path.abspath(run_dir)  # orbax wants absolute checkpoint paths
    device_count = jax.device_count()  # every process's devices: brax pmaps over all of them
    primary = distributed.is_primary()
    try:
        if primary or resume:
            run_cfg, restored = prepare_run_dir(run_dir, run_cfg, resume, given_fields)
        else:
            restored = None
        run_cfg.validate(device_count)
        env = build_env(run_cfg)  # validates workpieces and paths before anything compiles
    except ValueError:
        distributed.agree(False, REFUSED)
        raise
    distributed.agree(True, REFUSED)
    start_step, restore_params = (restored if restored else (0, None))
    remaining = run_cfg.ppo.num_timesteps - start_step
    if remaining <= 0:
        raise RunDirError(f"--resume: {run_dir!r} already reached {start_step} of "
                          f"{run_cfg.ppo.num_timesteps} steps; extend it with --ppo.num_timesteps")
    vers = versions()
    p = run_cfg.ppo
    num_evals = max(2, int(round(p.num_evals * remaining / p.num_timesteps)))
    factory = network_factory(run_cfg)
    if primary:
        os.makedirs(run_dir, exist_ok=True)
        saved_cfg = stage_user_files(run_cfg, run_dir)  # what config.json and policy.json record
        write_json(os.path.join(run_dir, "config.json"),
                   {"config": {"env": to_jsonable(saved_cfg.env),
                               "ppo": to_jsonable(saved_cfg.ppo)},
                    "versions": vers, "devices": device_count,
                    "processes": jax.process_count()})
        ckpts = RunCheckpoints(run_dir, solo=True)
        progress = Progress(run_dir, p.num_timesteps, start_step, run_cfg.env.episode_steps,
                            p.workpieces, log, removal=run_cfg.env.removal.enabled)
        evaluator = Evaluator(env, run_cfg)

    def validate_and_save(step, params, reached_unix):
        evaluation = evaluator.validation(params[:2])
        ckpts.save(start_step + int(step), params, validation_metrics(evaluation))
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
        with host_replication_check():  # brax's own check compiled for 40-45 s on a CPU
            ppo_train.train(
                environment=env, num_timesteps=remaining,
                wrap_env_fn=functools.partial(wrap_for_training,
                                              privileged_critic=p.privileged_critic),
                episode_length=run_cfg.env.episode_steps, num_envs=p.num_envs,
                learning_rate=p.learning_rate,
                learning_rate_schedule=p.learning_rate_schedule.upper(),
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
    # The best by `ppo.export_metric` among every complete checkpoint of the run, those of
    # earlier (killed) processes included: PPO with a constant step size can fall back late.
    best_step = ckpts.best_step(p.export_metric)
    best = ckpts.load(best_step)
    best_metrics = ckpts.metrics(best_step)
    ckpts.close()
    export_policy(run_dir, saved_cfg, best, best_step, vers)
    results, traces = evaluator.compare(best[:2])
    summary = {**results, "train_wall_s": train_s,
               "trained_env_steps": progress.last_step,
               "requested_env_steps": p.num_timesteps,
               "exported_checkpoint_step": best_step,
               "best_validation_episode_reward": best_metrics[VALIDATION_METRIC],
               "export_metric": p.export_metric,
               "exported_validation": best_metrics,
               "quality_bar": quality_bar(results, p.band_n)}
    if run_cfg.env.removal.enabled:
        summary["depth_goals"] = depth_goals(results)
    write_json(os.path.join(run_dir, "summary.json"), summary)
    if plots:
        from grind_mjx.evaluation import plots as plotting

        plotting.reward_curve(progress.csv_path, os.path.join(run_dir, "reward_curve.png"))
        plotting.force_traces({w: {c: traces[w][c]["wrench"][0] for c in ("none", "ppo")}
                               for w in traces}, run_cfg.env.control_period_s,
                              os.path.join(run_dir, "force_traces.png"),
                              target_force_n=run_cfg.env.target_force_n)
    return summary
