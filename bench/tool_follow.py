"""The tool along the part's normal against the tool held vertical: what it buys.

On the curved part, the ridge and a CAD part, on the same "evaluation" episodes in the twin:
the tool vertical and along the normal, each with the tool estimate's and the fixture's errors
(ERRORS); no control, the tuned PI, a policy trained with the tool vertical and one along the
normal (`--preset follow`). Also the trained runs' flags, times and quality bars, pictures of
the cell and force traces.
"""

import os
import sys
import time
from typing import List

if __name__ == "__main__":  # run, not read by bench/report.py
    os.environ.setdefault("MUJOCO_GL", "egl")  # the pictures' OpenGL, before MuJoCo loads
import numpy as np

import common
from page import n3, duration, table, each_result

from grind_mjx import policy_io
from grind_mjx.control import classical
from grind_mjx.evaluation import baselines, policy_config
from grind_mjx.evaluation.twin_eval import twin_metrics
from grind_mjx.task.config import CellConfig, MeshConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

ABOUT = common.About("The tool along the part's normal", "the tool along the normal against "
                     "vertical on curved, the ridge and a CAD part, with and without the tool "
                     "estimate's and the fixture's errors",
                     command="python bench/tool_follow.py --vertical-policy runs/default/policy.npz "
                     "--normal-policy runs/follow/policy.npz",
                     minutes=6)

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
                params = common.evaluation_episodes(cell, episodes, seed, part=wp)
                acts = {c: a for c, a in classical.controller_table(
                    cell.cfg, classical.PIGains(), policies["ppo_vertical"], np).items()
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
    from grind_mjx.task.overrides import flat_fields, from_jsonable
    from grind_mjx.training.run_config import PPOConfig

    config = common.read_json(os.path.join(run_dir, "config.json"))["config"]
    summary = common.read_json(os.path.join(run_dir, "summary.json"))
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
        params = common.evaluation_episodes(cell, 1)[0]
        acts = classical.controller_table(cell.cfg, classical.PIGains(), policies["ppo_normal"], np)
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
    parser = common.parser(__doc__, "tool_follow")
    parser.add_argument("--vertical-policy", required=True)
    parser.add_argument("--normal-policy", required=True)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--trained", nargs="*", default=[],
                        help="finished run directories whose training to record: their flags "
                             "(config fields off the defaults), time and quality bar")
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
    result["pictures"] = pictures(args.out, policies)
    result["wall_s"] = time.time() - t0
    common.save(args.out, result)
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        ctrls = ("none", "pi", "ppo_vertical", "ppo_normal")
        rows = [[part, errors] + [n3(data["force"][axis][errors][part][c]["mean_abs_err_n"])
                                  for axis in ("vertical", "normal") for c in ctrls]
                for part in data["parts"] for errors in data["errors"]]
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
                                               for c in ctrls], rows))
        pictures = data.get("pictures", {})
        if pictures:
            lines += [""] + [f"![{k}](../{r['dir']}/{v})" for k, v in pictures.items()]
        return lines

    return ["The tool along the part's normal against the tool held vertical "
            "([own-part.md](own-part.md#the-tool-along-the-parts-normal), "
            "`bench/tool_follow.py`):", ""] + each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
