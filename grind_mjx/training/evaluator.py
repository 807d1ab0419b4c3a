"""Closed-loop MJX evaluation of fixed episodes during and after training: one compiled
program for every workpiece and every controller, the quality bar, and the lines a run ends
with."""

from __future__ import annotations

from typing import Any, Dict, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from grind_mjx import control
from grind_mjx.control import classical, streams
from grind_mjx.control.classical import CONTROLLERS
from grind_mjx.evaluation import removal_metrics
from grind_mjx.mjx.batching import pad_batch
from grind_mjx.mjx.env import GrindEnv
from grind_mjx.mjx.rollout import make_closed_loop_rollout
from grind_mjx.task import metrics
from grind_mjx.training.policy import deterministic_act
from grind_mjx.training.run_config import RunConfig


def combined_act(act_ppo, env_cfg, gains: classical.PIGains):
    """One `act` for all of `CONTROLLERS` (`classical.controller_table`): the per-episode
    choice is an index into them, the shared argument the PPO parameters.

    All of them are computed and one is selected, so a single compiled rollout serves every
    controller, even mixed in one batch (each MJX compile costs tens of seconds on a CPU).
    """

    def act(obs, memory, index, ppo_params):
        table = classical.controller_table(
            env_cfg, gains, lambda o: act_ppo(o, memory, ppo_params)[0], jnp)
        options = {name: table[name](obs, memory) for name in CONTROLLERS}
        chosen = [index == i for i in range(len(CONTROLLERS))]
        action = jnp.select(chosen, [options[c][0] for c in CONTROLLERS])
        return action, jnp.select(chosen, [options[c][1] for c in CONTROLLERS])

    return act


def _canonical(params):
    """The policy parameters as a tuple of uncommitted arrays with strong dtypes. During
    training brax hands them over as jax arrays committed to a device, after a checkpoint
    load they are numpy arrays in a list, and the normaliser's epsilon may be a Python float:
    without this each form would compile its own copy of a rollout (tens of seconds each on
    a CPU)."""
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

    def __init__(self, env: GrindEnv, run_cfg: RunConfig,
                 gains: classical.PIGains = classical.PIGains()):
        self.env, self.run_cfg = env, run_cfg
        self.workpieces = tuple(run_cfg.ppo.workpieces)
        self.rollout = make_closed_loop_rollout(
            env, combined_act(deterministic_act(run_cfg), env.cfg, gains))
        self.width = run_cfg.ppo.num_eval_envs  # episodes per rollout call
        self.validation_count = self.width // len(self.workpieces)  # per workpiece

    def run(self, requests: Sequence[tuple], policy_params):
        """Each request `(workpiece, controller, count, stream)`: one controller on the first
        `count` episodes of a named stream (`grind_mjx.control.streams`) of one part, seeded by the
        run's seed. Returns one `(metrics, (count, T) traces)` per request; with removal on, the
        metrics hold "removal" (`grind_mjx.evaluation.removal_metrics.removal_metrics`).

        Every request of a stream meets the same episodes with the same sensor noise, so the
        controllers are compared on equal terms.
        """
        env, seed, width = self.env, self.run_cfg.ppo.seed, self.width
        policy_params = _canonical(policy_params)
        batches, spans, episodes = [], [], []
        for workpiece, controller, count, stream in requests:
            episodes.append(streams.episode_set(env.cell, count, stream, seed, workpiece))
            params = control.stack_params(episodes[-1], np.float32)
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
        for (lo, hi), drawn in zip(spans, episodes):
            trace = {k: v[lo:hi] for k, v in trace_all.items()}
            force = metrics.mask_after_termination(trace["normal_force_n"], trace["done"])
            ppo = self.run_cfg.ppo
            result = metrics.episode_metrics(force, params.target_force_n[lo:hi],
                                             env.cfg.control_period_s, ppo.settle_s, ppo.band_n)
            result["episode_reward"] = float(np.mean(np.sum(
                metrics.mask_after_termination(trace["reward"], trace["done"], 0.0), axis=1)))
            if "removal_depth_m" in trace:  # the depth each episode left, at its end
                result["removal"] = removal_metrics.removal_metrics(env.cell, drawn, trace)
            out.append((result, trace))
        return out

    def validation(self, policy_params) -> Dict[str, float]:
        """PPO on the validation episodes of every workpiece: the mean episode reward and
        |F - F_target| (N), overall and "<workpiece>/mean_abs_err_n".

        With removal on, also the depth the passes left: "<workpiece>/depth_cv" (the mean
        centre-line depth CV, `removal_metrics`) and "<workpiece>/depth_over_target" (mean
        depth / h*); "depth_cv", their geometric mean over the workpieces (each part's
        relative uniformity counts alike), and "depth_off_target", the worst part's
        |mean depth / h* - 1|.
        """
        runs = [r for r, _ in self.run([(w, "ppo", self.validation_count, "validation")
                                        for w in self.workpieces], policy_params)]
        out = {k: float(np.mean([r[k] for r in runs])) for k in ("episode_reward", "mean_abs_err_n")}
        out.update({f"{w}/mean_abs_err_n": r["mean_abs_err_n"]
                    for w, r in zip(self.workpieces, runs)})
        if "removal" in runs[0]:
            out.update(depth_figures({w: r["removal"] for w, r in zip(self.workpieces, runs)}))
        return out

    def compare(self, policy_params):
        """Every controller on the held-out summary episodes: (metrics, traces) per workpiece."""
        requests = [(w, c, self.run_cfg.ppo.summary_episodes, "summary")
                    for w in self.workpieces for c in CONTROLLERS]
        results, traces = {}, {}
        for (w, c, _, _), (result, trace) in zip(requests, self.run(requests, policy_params)):
            results.setdefault(w, {})[c] = result
            traces.setdefault(w, {})[c] = trace
        return results, traces


def depth_figures(removal_by_workpiece: Dict[str, Dict[str, float]]) -> Dict[str, float]:
    """The validation's depth figures (`Evaluator.validation`) from each workpiece's
    `removal_metrics`: per workpiece the CV and the mean depth over h*, then the CVs'
    geometric mean and the worst |mean depth / h* - 1|."""
    ratio = {w: d["depth_mean_um"] / d["target_depth_um"] for w, d in removal_by_workpiece.items()}
    out = {f"{w}/depth_cv": d["depth_cv"] for w, d in removal_by_workpiece.items()}
    out.update({f"{w}/depth_over_target": r for w, r in ratio.items()})
    cvs = [max(d["depth_cv"], 1e-12) for d in removal_by_workpiece.values()]  # log(0) guard
    out["depth_cv"] = float(np.exp(np.mean(np.log(cvs))))
    out["depth_off_target"] = float(max(abs(r - 1.0) for r in ratio.values()))
    return out


def quality_bar(results: Dict[str, Dict[str, Dict[str, float]]], band_n: float) -> Dict[str, Any]:
    """Per workpiece: PPO's mean |F - F_target| <= band and no control >= 5x worse."""
    out = {}
    for name, r in results.items():
        ppo, none = r["ppo"]["mean_abs_err_n"], r["none"]["mean_abs_err_n"]
        out[name] = {"ppo_mean_abs_err_n": ppo, "limit_n": band_n,
                     "none_over_ppo": none / max(ppo, 1e-12),
                     "met": bool(ppo <= band_n and none >= 5 * ppo)}
    return out


def depth_goals(results: Dict[str, Dict[str, Dict[str, Any]]]) -> Dict[str, Any]:
    """Per workpiece, PPO's `removal_metrics.depth_goals` against the PIs at the target force
    on the same episodes; {} where the run's episodes had no removal."""
    return {name: removal_metrics.depth_goals_of(r)
            for name, r in results.items() if "removal" in r.get("ppo", {})}


def summary_lines(summary: Dict[str, Any]) -> list:
    """One line per workpiece for the end of a run: the mean |F - F_target| of PPO, the PI and
    no control, and the force quality bar; for a run with removal on, the depth goals in its
    place (a policy aimed at a depth leaves the target force on purpose)."""
    lines = []
    for wp, bar in summary["quality_bar"].items():
        r = summary[wp]
        line = (f"{wp:>8}: mean|F-Ft| ppo {r['ppo']['mean_abs_err_n']:.3f} N, pi "
                f"{r['pi']['mean_abs_err_n']:.3f} N, none {r['none']['mean_abs_err_n']:.3f} N; ")
        goals = summary.get("depth_goals", {}).get(wp)
        if goals is None:
            line += f"quality bar {'met' if bar['met'] else 'NOT met'}"
        else:
            line += "ppo " + removal_metrics.goals_text(goals)
        lines.append(line)
    return lines
