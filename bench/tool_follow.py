"""The tool along the part's normal: what it buys and what it costs, in both engines.

    python bench/tool_follow.py --vertical-policy runs/default/policy.npz \\
        --normal-policy runs/follow/policy.npz [--episodes 16] [--out DIR]

On the curved part, the ridge and a CAD part (`assets/parts/blade_section.stl`, millimetres),
on the same episodes of the "evaluation" stream: the tool vertical and along the normal, each
with the compensation's tool estimate exact or off (TOOL_ERROR) and the part in its fixture as
taught or off (FIXTURE_ERROR); no control, the tuned PI and two policies, one trained with the
tool vertical (the default run) and one along the normal (`--preset follow`). The twin scores
each after the policy's settling time (mean |F - F_target|). Then the cost of following the
normal per control period in the twin (one episode) and in MJX (a batch), MJX against the twin
on the ridge with the tool along the normal (zero and gentle dz, 1,500 and 20,000 N/m), the
inertial term's share of the compensation, pictures of the cell and force traces.
Writes result.json, traces.png, cell_ridge.png and cell_mesh.png into --out.
"""

from __future__ import annotations

import argparse
from typing import Dict, List
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import common  # noqa: E402  (bench/common.py)
from common import read, n3, duration, thousands, table, each  # noqa: E402

if __name__ == "__main__":  # run, not read by bench/report.py: the engines' settings first
    os.environ.setdefault("MUJOCO_GL", "egl")  # the pictures' OpenGL, before MuJoCo loads
    from grind_mjx import runtime

    runtime.set_xla_flags()
import numpy as np  # noqa: E402

from grind_mjx import control, policy_io  # noqa: E402
from grind_mjx.control import classical, streams  # noqa: E402
from grind_mjx.control.classical import PIGains  # noqa: E402
from grind_mjx.evaluation import baselines, policy_config  # noqa: E402
from grind_mjx.evaluation.twin_eval import twin_metrics  # noqa: E402
from grind_mjx.task.config import CellConfig, MeshConfig  # noqa: E402
from grind_mjx.task.overrides import with_overrides  # noqa: E402
from grind_mjx.twin.cell import Cell  # noqa: E402
from grind_mjx.twin.twin import Twin  # noqa: E402

TITLE = "The tool along the part's normal"
DESCRIPTION = ("the tool along the normal against vertical on curved, the ridge and a CAD part; MJX "
               "against the twin; costs; free air")
COMMAND = ("python bench/tool_follow.py --vertical-policy runs/default/policy.npz --normal-policy "
           "runs/follow/policy.npz")
MINUTES = 6

PARTS = ("curved", "ridge", "mesh")
CAD_PART = MeshConfig(path=os.path.join(common.ROOT, "assets", "parts", "blade_section.stl"),
                      unit_m=0.001, waypoints_xy_m=((-0.05, -0.02), (0.0, 0.008), (0.05, 0.025)))
TOOL_ERROR = {"tool_mass_error_range_kg": (-0.005, 0.005), "tool_com_error_m": 0.003}
FIXTURE_ERROR = {"fixture_tilt_range_deg": 1.0, "fixture_shift_range_m": 0.002}
ERRORS = {"exact": {}, "tool_estimate": TOOL_ERROR, "fixture": FIXTURE_ERROR,
          "both": {**TOOL_ERROR, **FIXTURE_ERROR}}
"""The compensation's and the fixture's errors of each column: `--preset follow`'s ranges."""
KEEP = ("mean_abs_err_n", "terminated_frac", "mean_abs_ddz_um")


def cell_for(axis: str, errors: dict, parts=PARTS) -> Cell:
    cfg = with_overrides(CellConfig(), {"tool_axis": axis, "mesh": CAD_PART, **errors})
    return Cell.build(cfg=cfg, parts=parts)


def force_table(policies, episodes: int, seed: int) -> dict:
    """axis -> errors -> part -> controller -> KEEP metrics, in the twin."""
    scoring = policy_config.Scoring.of(policies["ppo_normal"])
    table = {}
    for axis in ("vertical", "normal"):
        for name, errors in ERRORS.items():
            cell = cell_for(axis, errors)
            for policy in policies.values():
                assert policy.observation_size == cell.cfg.observation_size
            row = table.setdefault(axis, {}).setdefault(name, {})
            for wp in PARTS:
                params = streams.episode_set(cell, episodes, "evaluation", seed, part=wp)
                acts = {c: a for c, a in classical.controller_table(
                    cell.cfg, PIGains(), policies["ppo_vertical"], np).items()
                    if c in ("none", "pi")}
                acts.update({c: (lambda obs, memory, p=p: (p(obs), memory))
                             for c, p in policies.items()})
                row[wp] = {}
                for c, act in acts.items():
                    traces = baselines.run_episode_traces(cell, act, params, seed)
                    m = twin_metrics(traces, params, cell.cfg, scoring)
                    row[wp][c] = {k: float(m[k]) for k in KEEP}
                print(axis, name, wp, {c: round(v["mean_abs_err_n"], 3)
                                       for c, v in row[wp].items()}, flush=True)
    return table


def trained_run(run_dir: str) -> dict:
    """A finished run's config fields that differ from the defaults, its training time and
    its summary's quality bar per part."""
    import json

    from grind_mjx.task.overrides import flat_fields, from_jsonable
    from grind_mjx.training.run_config import PPOConfig

    with open(os.path.join(run_dir, "config.json")) as f:
        config = json.load(f)["config"]
    with open(os.path.join(run_dir, "summary.json")) as f:
        summary = json.load(f)
    changed = {}
    for prefix, cls in (("env", CellConfig), ("ppo", PPOConfig)):
        defaults = flat_fields(cls())
        for key, value in flat_fields(from_jsonable(cls, config[prefix])).items():
            if value != defaults[key]:
                changed[f"{prefix}.{key}"] = value
    return {"changed_fields": changed, "train_wall_s": summary["train_wall_s"],
            "quality_bar": summary["quality_bar"],
            "pi_mean_abs_err_n": {w: summary[w]["pi"]["mean_abs_err_n"]
                                  for w in summary["quality_bar"]}}


def twin_cost(steps: int = 200) -> dict:
    """Control periods per second of one twin episode on the ridge, vertical and normal."""
    out = {}
    for axis in ("vertical", "normal"):
        twin = Twin(cell_for(axis, {}, ("ridge",)))
        params = control.nominal_params(0)._replace(stiffness_n_per_m=2000.0, friction=0.3,
                                                    target_force_n=10.0)
        best = 0.0
        for _ in range(3):  # the best of three: the least disturbed by the host's load
            t0 = time.perf_counter()
            twin.rollout(params, np.zeros(steps))
            best = max(best, steps / (time.perf_counter() - t0))
        out[axis] = best
    return out


def mjx_cost_and_agreement(batch: int = 64, steps: int = 100) -> dict:
    """MJX control periods per second over a batch on the ridge, vertical and normal; and with
    the tool along the normal, MJX's force against the twin's (RMS over the target)."""
    import jax

    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout

    out = {"batch": batch, "steps": steps}
    for axis in ("vertical", "normal"):
        cell = cell_for(axis, {}, ("ridge",))
        rollout = jax.jit(jax.vmap(make_rollout(GrindEnv(cell))))
        params = streams.episode_set(cell, batch, "evaluation", 0)
        stacked = control.stack_params(params, np.float32)
        dz = np.zeros((batch, steps), np.float32)
        keys = jax.random.split(jax.random.PRNGKey(0), batch)
        t0 = time.perf_counter()
        jax.block_until_ready(rollout(stacked, dz, keys))
        out[f"{axis}_compile_and_first_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        jax.block_until_ready(rollout(stacked, dz, keys))
        out[f"{axis}_control_steps_per_s"] = batch * steps / (time.perf_counter() - t0)
        if axis == "normal":
            out["mjx_vs_twin"] = _agreement(cell, rollout)
    return out


def _agreement(cell, rollout) -> list:
    import jax

    rows = []
    rng = np.random.default_rng(0)
    t = np.arange(cell.cfg.episode_steps)
    for k in (1500.0, 20000.0):
        for gentle in (False, True):
            p = control.reteach_for_stiffness(control.as_params(
                control.EpisodeParams(0.0, k, 0.3, 10.0, np.zeros(6)), np, np.float64),
                cell.consts, cell.cfg, np)
            dz = (np.clip(0.3 * np.sin(2 * np.pi * t / 50) + 0.05 * rng.normal(size=len(t)),
                          -1, 1) * min(1.0, 2000.0 / k) if gentle else np.zeros(len(t)))
            trace = rollout(control.stack_params([p], np.float32), dz[None].astype(np.float32),
                            jax.random.PRNGKey(0)[None])
            twin = Twin(cell).rollout(p, dz)
            mjx_force = np.asarray(trace["normal_force_n"][0])
            rms = float(np.sqrt(np.mean((mjx_force - twin["normal_force_n"]) ** 2)))
            rows.append({"stiffness_n_per_m": k, "dz": "gentle" if gentle else "zero",
                         "rms_force_diff_n": rms, "rms_over_target": rms / 10.0,
                         "twin_max_tool_normal_angle_deg":
                             float(twin["tool_normal_angle_deg"].max())})
    return rows


def inertial_share() -> dict:
    """In free air 30 mm off each part, the tool along the normal, at 5 and 20 mm/s: the
    compensated force's largest and median magnitude (N) after 10 periods, against the
    compensation's m g, and the same with the inertial term m a subtracted, a the tool's
    mean acceleration over the period from the joints' velocities at its ends (what a
    controller would have from its encoders); and the path's centripetal m v^2 / R on the
    ridge."""
    import mujoco

    out = {}
    lifted = {"initial_offset_centre_m": -0.03, "initial_offset_range_m": 0.0,
              "sensor_noise_std_n": 0.0, "sensor_bias_range_n": 0.0}
    for wp in ("curved", "ridge"):
        for feed in (0.005, 0.02):
            cfg = with_overrides(CellConfig(), {"tool_axis": "normal", "feed_speed_m_per_s": feed,
                                                **lifted})
            cell = Cell.build(wp, cfg)
            twin = Twin(cell)
            twin.reset(control.nominal_params(0)._replace(
                offset_m=-0.03, stiffness_n_per_m=2000.0, friction=0.3, target_force_n=10.0))
            jac = np.zeros((3, twin.model.nv))

            def com_velocity():
                mujoco.mj_jacSubtreeCom(twin.model, twin.data, jac, cell.ids.tool_body)
                return jac @ twin.data.qvel

            before, plain, inertial, raw_xy = com_velocity(), [], [], []
            for _ in range(cell.cfg.episode_steps):
                _, _, _, info = twin.step(0.0)
                now = com_velocity()
                accel = (now - before) / cell.cfg.control_period_s
                before = now
                rot = twin.data.site_xmat[cell.ids.ft_site].reshape(3, 3)
                force = info["wrench"][:3]
                plain.append(np.linalg.norm(force))
                inertial.append(np.linalg.norm(force - cell.consts.tool_mass_kg * rot.T @ accel))
                raw_xy.append(info["wrench_raw"][:2])
            plain, inertial = np.array(plain[10:]), np.array(inertial[10:])
            weight = cell.consts.tool_mass_kg * control.GRAVITY_M_PER_S2
            out[f"{wp}_{feed * 1000:g}mm_s"] = {
                "max_n": float(plain.max()), "median_n": float(np.median(plain)),
                "max_over_weight": float(plain.max() / weight),
                "with_inertial_term_max_n": float(inertial.max()),
                "with_inertial_term_median_n": float(np.median(inertial)),
                "raw_xy_range_n": float(np.ptp(np.array(raw_xy[10:]), axis=0).max())}
    from grind_mjx.task import workpieces

    radius = workpieces.RIDGE_RADIUS_M + 0.015
    out["ridge_centripetal_over_weight"] = 0.02 ** 2 / radius / control.GRAVITY_M_PER_S2
    return out


def pictures(out_dir: str, policies) -> dict:
    """The cell on the ridge and on the CAD part with the tool along the normal, and the force
    traces of the first ridge episode with the tool vertical and along the normal."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawn = {}
    try:
        from grind_mjx.evaluation.render import render_cell

        for wp in ("ridge", "mesh"):
            path = os.path.join(out_dir, f"cell_{wp}.png")
            render_cell(wp, path, with_overrides(CellConfig(), {"tool_axis": "normal",
                                                                "mesh": CAD_PART}))
            drawn[wp] = os.path.basename(path)
    except Exception as exc:  # noqa: BLE001 - no OpenGL: the numbers still stand
        print(f"no pictures of the cell ({type(exc).__name__}: {exc})")
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, axis in zip(axes, ("vertical", "normal")):
        cell = cell_for(axis, {}, ("ridge",))
        params = streams.episode_set(cell, 1, "evaluation", 0)[0]
        acts = classical.controller_table(cell.cfg, PIGains(), policies["ppo_normal"], np)
        t = np.arange(cell.cfg.episode_steps) * cell.cfg.control_period_s
        for name, label in (("none", "no control"), ("pi", "PI"),
                            ("ppo", "PPO (--preset follow)")):
            trace = Twin(cell).rollout(params, baselines.stateful(acts[name], params))
            ax.plot(t[:len(trace["normal_force_n"])], trace["normal_force_n"], label=label, lw=1)
        ax.axhline(cell.cfg.target_force_n, color="k", lw=0.6, ls="--")
        ax.set_title(f"ridge, tool {axis}")
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("force along the normal (N)")
    axes[1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "traces.png"), dpi=110)
    drawn["traces"] = "traces.png"
    return drawn


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vertical-policy", required=True)
    parser.add_argument("--normal-policy", required=True)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-mjx", action="store_true", help="skip MJX's cost and agreement")
    parser.add_argument("--trained", nargs="*", default=[],
                        help="finished run directories whose training to record: their flags "
                             "(config fields off the defaults), time and quality bar")
    parser.add_argument("--out", default=common.default_dir("tool_follow"))
    args = parser.parse_args(argv)
    policies = {"ppo_vertical": policy_io.load(args.vertical_policy),
                "ppo_normal": policy_io.load(args.normal_policy, "--normal-policy")}
    os.makedirs(args.out, exist_ok=True)
    t0 = time.time()
    result = {"episodes_per_part": args.episodes, "seed": args.seed, "parts": list(PARTS),
              "cad_part": {"path": os.path.relpath(CAD_PART.path, common.ROOT),
                           "unit_m": CAD_PART.unit_m, "waypoints_xy_m": CAD_PART.waypoints_xy_m},
              "errors": ERRORS, "policies": {k: os.path.abspath(v) for k, v in (
                  ("ppo_vertical", args.vertical_policy), ("ppo_normal", args.normal_policy))}}
    result["trained"] = {os.path.basename(os.path.normpath(d)): trained_run(d)
                         for d in [os.path.dirname(args.vertical_policy),
                                   os.path.dirname(args.normal_policy), *args.trained]}
    result["force"] = force_table(policies, args.episodes, args.seed)
    result["twin_control_steps_per_s"] = twin_cost()
    result["inertial"] = inertial_share()
    if not args.no_mjx:
        result["mjx"] = mjx_cost_and_agreement()
    result["pictures"] = pictures(args.out, policies)
    result["wall_s"] = time.time() - t0
    common.save(os.path.join(args.out, "result.json"), result)
    return 0



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def render(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        ctrls = ("none", "pi", "ppo_vertical", "ppo_normal")
        rows = [[part, errors] + [n3(data["force"][axis][errors][part][c]["mean_abs_err_n"])
                                  for axis in ("vertical", "normal") for c in ctrls]
                for part in data["parts"] for errors in data["errors"]]
        cost = data["twin_control_steps_per_s"]
        trained = [[name, ", ".join(f"`{k}`" for k in run["changed_fields"]
                                    if k.startswith(("env.tool", "env.fixture", "ppo.workpieces"))),
                    part, n3(bar["ppo_mean_abs_err_n"]), n3(run["pi_mean_abs_err_n"][part]),
                    f"{bar['none_over_ppo']:.0f}", "met" if bar["met"] else "missed",
                    duration(run["train_wall_s"])]
                   for name, run in data.get("trained", {}).items()
                   for part, bar in run["quality_bar"].items()]
        lines = (["The runs, on their own summary episodes in MJX (the quality bar: PPO <= 0.2 N, "
                  "no control at least 5x worse):", ""]
                 + table(["run", "fields set", "part", "PPO N", "PI N", "none / PPO", "bar",
                          "training"], trained) + [""] if trained else [])
        lines += ([f"Mean abs force error (N) after settling, {data['episodes_per_part']} "
                  f"episodes per part of the evaluation stream (twin); the CAD part is "
                  f"`{data['cad_part']['path']}`; PPO trained with the tool vertical (the "
                  "default run) and along the normal (`--preset follow`); the errors are the "
                  "follow preset's: the tool estimate's 5 g and 3 mm, the fixture's 1 degree "
                  "and 2 mm:", ""]
                 + table(["part", "errors"] + [f"{axis}: {c}" for axis in ("vertical", "normal")
                                               for c in ctrls], rows)
                 + ["", f"One twin episode on the ridge: {thousands(cost['vertical'])} control "
                        f"periods a second with the tool vertical, {thousands(cost['normal'])} "
                        "along the normal."])
        if "mjx" in data:
            m = data["mjx"]
            lines += ["", f"MJX, {m['batch']} episodes of {m['steps']} periods on the ridge: "
                          f"{thousands(m['vertical_control_steps_per_s'])} control periods a "
                          f"second with the tool vertical, "
                          f"{thousands(m['normal_control_steps_per_s'])} along the normal "
                          f"(compiling and the first batch: "
                          f"{duration(m['vertical_compile_and_first_s'])} and "
                          f"{duration(m['normal_compile_and_first_s'])}). MJX against the twin "
                          "on the ridge with the tool along the normal:", ""]
            lines += table(["N/m", "dz", "RMS force difference N", "over the target",
                            "twin's largest tool-normal angle deg"],
                           [[thousands(x["stiffness_n_per_m"]), x["dz"], n3(x["rms_force_diff_n"]),
                             f"{x['rms_over_target']:.4f}",
                             f"{x['twin_max_tool_normal_angle_deg']:.2f}"]
                            for x in m["mjx_vs_twin"]])
        inertial = data["inertial"]
        lines += ["", "In free air 30 mm off the part with the tool along the normal, what "
                      "the compensation of the tool's weight leaves (N, after 10 periods), "
                      "and with the inertial term m a from the joints' velocities also "
                      f"subtracted; the ridge's centripetal m v^2 / R is "
                      f"{100 * inertial['ridge_centripetal_over_weight']:.2f} % of the "
                      "weight:", ""]
        lines += table(["part, feed", "largest N", "median N", "largest over m g",
                        "with m a: largest N", "with m a: median N", "raw x/y range N"],
                       [[k.replace("_", ", ").replace("mm, s", "mm/s"), n3(v["max_n"]),
                         n3(v["median_n"]), f"{v['max_over_weight']:.3f}",
                         n3(v["with_inertial_term_max_n"]),
                         n3(v["with_inertial_term_median_n"]), n3(v["raw_xy_range_n"])]
                        for k, v in inertial.items() if isinstance(v, dict)])
        pictures = data.get("pictures", {})
        if pictures:
            lines += [""] + [f"![{k}](../{r['dir']}/{v})" for k, v in pictures.items()]
        return lines

    return ["The tool along the part's normal against the tool held vertical "
            "([own-part.md](own-part.md#the-tool-along-the-parts-normal), "
            "`bench/tool_follow.py`):", ""] + each(results, one)


if __name__ == "__main__":
    sys.exit(main())
