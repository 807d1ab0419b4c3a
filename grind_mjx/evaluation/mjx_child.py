"""The MJX side of `evaluate.py`, run as a child process so the evaluation itself stays JAX-free
(`start` and `finish`, which the evaluation calls, import no JAX).

    python -m grind_mjx.evaluation.mjx_child REQUEST.json RESULT.json

The request names the policy, the environment config, the episodes (EpisodeParams lists per
workpiece) and the sweep; the result holds, per workpiece, the MJX normal-force traces of each
controller on exactly those episodes (for the sim2sim gap), the sweep's traces (every
stiffness, every controller and every workpiece in one batched rollout, one compiled program),
with removal on the removal figures of both (the grids themselves stay in the child), and the
export check (numpy vs brax's JAX policy on the given observations).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Dict

import numpy as np

from grind_mjx import control, runtime
from grind_mjx.control.classical import CONTROLLERS
from grind_mjx.evaluation import removal_metrics
from grind_mjx.task.overrides import to_jsonable


def start(policy_path, cfg, episode_sets, sweep_sets, per_point, obs, seed, gains, tmp):
    """Starts the MJX part in a child process (this one must not import JAX); returns the
    handle for `finish`. The request: the policy, the config `cfg`, the episodes and the sweep
    (`per_point` episodes per stiffness) per workpiece, the export check's observations `obs`,
    the seed and the PI gains; its files go in `tmp`."""
    request = {"policy": os.path.abspath(policy_path), "env_config": to_jsonable(cfg),
               "seed": seed, "pi_gains": {"kp": gains.kp, "ki": gains.ki},
               "sweep_episodes_per_point": per_point,
               "export_check_obs": np.asarray(obs).tolist(),
               "workpieces": {w: {"episodes": [control.params_to_dict(p) for p in episode_sets[w]],
                                  "sweep": [control.params_to_dict(p) for p in sweep_sets[w]]}
                              for w in episode_sets}}
    req_path, res_path = os.path.join(tmp, "mjx_request.json"), os.path.join(tmp, "mjx.json")
    with open(req_path, "w") as f:
        json.dump(request, f)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [root] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}
    stderr = open(os.path.join(tmp, "mjx_stderr.txt"), "w+")
    proc = subprocess.Popen([sys.executable, "-m", "grind_mjx.evaluation.mjx_child", req_path, res_path],
                            stdout=subprocess.DEVNULL, stderr=stderr, env=env)
    return proc, stderr, req_path, res_path


def finish(child) -> Dict:
    """Waits for the child of `start`; its result, or RuntimeError with its stderr."""
    proc, stderr, req_path, res_path = child
    returncode = proc.wait()
    stderr.seek(0)
    err = stderr.read()
    stderr.close()
    os.remove(stderr.name)
    if returncode != 0:
        raise RuntimeError(f"the MJX evaluation failed:\n{err[-4000:]}")
    with open(res_path) as f:
        result = json.load(f)
    os.remove(req_path)
    os.remove(res_path)
    return result


def main(request_path: str, result_path: str) -> int:
    runtime.split_cpu_into_devices()  # the batch runs on every core (grind_mjx.mjx.batching)
    import jax
    import jax.numpy as jnp

    from grind_mjx import policy_io
    from grind_mjx.control import classical
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_closed_loop_rollout
    from grind_mjx.task import metrics
    from grind_mjx.task.config import CellConfig
    from grind_mjx.task.overrides import from_jsonable
    from grind_mjx.training.evaluator import combined_act
    from grind_mjx.training.policy import brax_params_from_export, deterministic_act
    from grind_mjx.training.run_config import PPOConfig, RunConfig
    from grind_mjx.twin.cell import Cell

    runtime.enable_compilation_cache()
    with open(request_path) as f:
        req = json.load(f)
    policy = policy_io.load(req["policy"])
    env_cfg = from_jsonable(CellConfig, req["env_config"])
    ppo_cfg = from_jsonable(PPOConfig, policy.meta["ppo_config"])
    run_cfg = RunConfig(env=env_cfg, ppo=ppo_cfg)
    params = brax_params_from_export(policy)
    act_ppo = deterministic_act(run_cfg, env_cfg)
    gains = classical.PIGains(**req["pi_gains"])
    result = {"workpieces": {}}

    obs = np.asarray(req["export_check_obs"], np.float32)
    jax_actions = jax.jit(jax.vmap(lambda o: act_ppo(o, jnp.zeros(1), params)[0]))(obs)
    result["export_check"] = {
        "max_abs_action_diff": float(np.max(np.abs(np.asarray(jax_actions)[:, 0]
                                                   - policy(obs)[:, 0]))),
        "observations": int(len(obs))}

    # One cell holds every workpiece, so one compiled rollout serves them all; an episode's
    # part index (0 in the twin's one-part cells) is remapped to this cell's.
    names = list(req["workpieces"])
    env = GrindEnv(Cell.build(names[0], env_cfg, parts=names))
    rollout = make_closed_loop_rollout(env, combined_act(act_ppo, env.cfg, gains))
    rows, episode_params = [], []
    for wp, spec in req["workpieces"].items():
        batches = {"episodes": spec["episodes"], "sweep": spec.get("sweep", [])}
        for name in ("episodes", "sweep"):
            for p in batches[name]:
                episode = control.params_from_dict(p)._replace(part=env.cell.part_index(wp))
                for c in range(len(CONTROLLERS)):
                    rows.append((wp, name, c))
                    episode_params.append(episode)
    # Every (workpiece, episode, controller) is one row of one batch: a single program call.
    stacked = control.stack_params(episode_params, np.float32)
    choice = jnp.asarray([c for _, _, c in rows], jnp.int32)
    keys = jax.random.split(jax.random.PRNGKey(req["seed"]), len(rows))
    trace = rollout(stacked, keys, choice, params)
    force = metrics.mask_after_termination(trace["normal_force_n"], trace["done"])
    for wp in names:
        result["workpieces"][wp] = {"episodes": {c: [] for c in CONTROLLERS},
                                    "sweep": {c: [] for c in CONTROLLERS}}
    for row, (wp, name, c) in enumerate(rows):
        result["workpieces"][wp][name][CONTROLLERS[c]].append(force[row].tolist())
    if "removal_depth_m" in trace:  # the grids stay here: their figures go back
        grids = {k: np.asarray(v) for k, v in trace.items() if k in removal_metrics.GRID_KEYS}
        for wp in names:
            result["workpieces"][wp]["removal"] = _removal_figures(
                env.cell, rows, episode_params, grids, wp, req["sweep_episodes_per_point"])
    with open(result_path, "w") as f:
        json.dump(result, f)
    return 0


def _removal_figures(cell, rows, episode_params, grids, workpiece, per_point):
    """One part's removal figures (`removal_metrics.removal_metrics`) from the batch's end
    grids: {"episodes": {controller: figures}, "sweep": {controller: [figures of each sweep
    point's `per_point` episodes]}}; `rows` names each batch row (workpiece, set, controller
    index)."""

    def figures(index):
        return removal_metrics.removal_metrics(cell, [episode_params[i] for i in index],
                                               {k: v[index] for k, v in grids.items()})

    out = {"episodes": {}, "sweep": {}}
    for c, name in enumerate(CONTROLLERS):
        episodes, sweep = ([i for i, row in enumerate(rows) if row == (workpiece, kind, c)]
                           for kind in ("episodes", "sweep"))
        out["episodes"][name] = figures(episodes)
        out["sweep"][name] = [figures(sweep[j:j + per_point])
                              for j in range(0, len(sweep), per_point)]
    return out


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
