"""Write docs/results.md and docs/experiments.md from the results data in bench/results/.

    python bench/report.py            # rewrite both pages
    python bench/report.py --check    # exit 1 if either page differs from what the data gives

Every result is a folder `bench/results/<benchmark>/<variant>/` with a `meta.json`
(`bench/record.py`). docs/results.md shows, per benchmark, its "current" variants: the
numbers, the command, the date, the commit and the machine. docs/experiments.md has one line
for every "superseded" or "dropped" variant, with its conclusion and its folder. Both pages
are generated: edit the data or this script, never the pages.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import sys
from typing import Callable, Dict, List

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))  # its sibling scripts, however it is loaded
from grind_mjx.control.classical import CONTROLLERS  # noqa: E402  (numpy only)
from grind_mjx.evaluation import removal_metrics  # noqa: E402  (numpy only)
from grind_mjx.evaluation.report import latency_summary  # noqa: E402  (numpy only)
import quality_bar as quality_bar_script  # noqa: E402  (bench/quality_bar.py: its worst-of-runs)

RESULTS = os.path.join(ROOT, "bench", "results")
DOCS = os.path.join(ROOT, "docs")
REQUIRED_META = ("benchmark", "variant", "command", "commit", "date", "machine", "alone",
                 "status")
CONSTANT_FORCE = removal_metrics.CONSTANT_FORCE_CONTROLLERS
"""The constant-force controllers a removal policy is judged against: the PIs, and the compared
force policy where the evaluation ran one (evaluate.py --compare-policy)."""
FAMILY = {"planar": "planar", "curved": "curved", "procedural": "random parts",
          "heightmap": "height map"}


# ---------------------------------------------------------------------------------------------
# READING


def load_results(results_dir: str = RESULTS) -> List[dict]:
    """Every result: {"meta", "dir" (relative to the repository), "files": {name: path}}.
    Raises ValueError naming a folder whose meta.json lacks a required field."""
    out = []
    for bench in sorted(os.listdir(results_dir)):
        bench_dir = os.path.join(results_dir, bench)
        if not os.path.isdir(bench_dir):
            continue
        for variant in sorted(os.listdir(bench_dir)):
            folder = os.path.join(bench_dir, variant)
            meta_path = os.path.join(folder, "meta.json")
            if not os.path.isfile(meta_path):
                raise ValueError(f"{os.path.relpath(folder, ROOT)}: no meta.json")
            with open(meta_path) as f:
                meta = json.load(f)
            missing = [k for k in REQUIRED_META if k not in meta]
            if missing:
                raise ValueError(f"{os.path.relpath(meta_path, ROOT)}: missing {missing}")
            files = {n: os.path.join(folder, n) for n in sorted(os.listdir(folder))
                     if n != "meta.json"}
            out.append({"meta": meta, "dir": os.path.relpath(folder, ROOT), "files": files})
    return out


def read(result: dict, name: str):
    """A data file of a result: JSON as Python values, CSV as a list of row dicts."""
    path = result["files"][name]
    with open(path, newline="") as f:
        return list(csv.DictReader(f)) if name.endswith(".csv") else json.load(f)


# ---------------------------------------------------------------------------------------------
# FORMATTING


def n3(x) -> str:
    return f"{x:.3f}"


def duration(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s} s" if m else f"{s} s"


def thousands(x: float) -> str:
    return f"{x:,.0f}"


def table(header: List[str], rows: List[List[str]]) -> List[str]:
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(r) + " |" for r in rows])


def provenance(result: dict) -> List[str]:
    m = result["meta"]
    machine = m["machine"]
    gpu = ", ".join(machine["gpu"]) if machine.get("gpu") else "no GPU"
    alone = {True: "alone", False: "beside other jobs", None: "load not recorded"}[m["alone"]]
    commit = (m["commit"] or "?")[:12]
    note = f" ({m['note']})" if m.get("note") else ""
    return [f"`{m['command']}`{note}", "",
            f"{m['date']}, commit `{commit}`, {machine['cpu']}, {machine['cores']} cores, "
            f"{gpu}, {alone}. Data: `{result['dir']}/`."]


def each(results: List[dict], render: Callable[[dict], List[str]]) -> List[str]:
    """`render(result)` of every result, each followed by where it came from."""
    lines = []
    for r in results:
        body = render(r)
        lines += (body + [""] if body else []) + provenance(r) + [""]
    return lines


# ---------------------------------------------------------------------------------------------
# ONE SECTION PER BENCHMARK (the current variants)


def quality_bar_runs(bar: dict) -> List[dict]:
    """The runs of a quality_bar.json: one per seed (a result older than --seeds holds one run
    at its top level)."""
    return bar["runs"] if "runs" in bar else [bar]


def verdict(run: dict) -> str:
    """The quality bar's verdict of one run, and the twin margin's when it was judged."""
    bar = "met" if all(b["met"] for b in run["quality_bar"].values()) else "missed"
    if "twin" not in run:
        return bar
    margin = "met" if all(m["met"] for m in run["twin"].values()) else "missed"
    return f"bar {bar}, margin {margin}"


def band_time(ttq, band: str) -> str:
    """When validation first met `band` on both parts, from a time_to_quality.json (or "-")."""
    seconds = ttq["bands_n"][band]["seconds"] if ttq else None
    return duration(seconds) if seconds is not None else "-"


def quality_bar(results: List[dict]) -> List[str]:
    rows = []
    for r in results:
        bar = read(r, "quality_bar.json")
        ttq = read(r, "time_to_quality.json") if "time_to_quality.json" in r["files"] else None
        for i, run in enumerate(quality_bar_runs(bar)):
            summary, twin = run["quality_bar"], run.get("twin", {})
            seed = "" if run.get("seed") is None else f" seed {run['seed']}"
            worst_twin = quality_bar_script.worst([run])
            rows.append([r["meta"]["variant"] + seed, r["meta"]["machine"]["cpu"],
                         duration(run["command_wall_s"]) if run["command_wall_s"] else "-",
                         band_time(ttq, "0.3") if i == 0 else "-",
                         band_time(ttq, "0.2") if i == 0 else "-",
                         " / ".join(n3(summary[w]["ppo_mean_abs_err_n"]) for w in summary),
                         " / ".join(n3(worst_twin[f"{w}_twin"]) if f"{w}_twin" in worst_twin
                                    else "-" for w in summary) if twin else "-",
                         verdict(run)])
    lines = ["The default `python train.py`, from the command to the last file, compiling "
             "included (cold: an empty compilation cache; with several seeds the first run is "
             "cold and the later ones load its programs). Validation is checked once per "
             "epoch (286,720 steps by default), so the times to a band are known to within "
             "one epoch. The twin "
             "column is the worst of evaluate.py's first two episode sets; the margin asks "
             "curved <= 0.16 N and planar <= 0.07 N and <= the tuned PI there. A fixed seed "
             "is bit-identical on one machine; on another CPU the learner's sums round "
             "differently and the summary is another draw of the same training.", ""]
    lines += table(["variant", "CPU", "whole command", "validation <= 0.3 N, both parts",
                    "<= 0.2 N, both parts", "summary PPO planar / curved, N",
                    "twin PPO planar / curved, N", "verdict"], rows) + [""]
    return lines + each(results, lambda r: [])


def evaluation_tables(report: dict) -> List[str]:
    """The scenarios and the twin's sweep of one evaluate.py report.json."""
    lines = [f"{report['episodes']} `evaluation` episodes per part, in the twin, mean "
             "|F - F_target| after settling (N):", ""]
    lines += table(["part", *CONTROLLERS],
                   [[FAMILY.get(w, w)] + [n3(report["scenarios"][w][c]["mean_abs_err_n"])
                                          for c in CONTROLLERS]
                    for w in report["scenarios"]])
    twin = [row for row in report["sweep"] if row["engine"] == "twin"]
    if twin:
        ks = sorted({row["stiffness_n_per_m"] for row in twin})
        lines += ["", f"The stiffness sweep, {report['sweep_episodes_per_point']} `sweep` "
                  "episodes per point (N/m), in the twin:", ""]
        body = []
        for w in report["scenarios"]:
            for c in ("pi", "scheduled_pi", "ppo"):
                by_k = {row["stiffness_n_per_m"]: row[c]["mean_abs_err_n"] for row in twin
                        if row["workpiece"] == w}
                body.append([f"{FAMILY.get(w, w)} {c}"] + [n3(by_k[k]) for k in ks])
        lines += table(["part, controller", *(thousands(k) for k in ks)], body)
    lines += ["", latency_summary(report["inference_latency_us"])]
    if "export_check" in report:
        lines.append(f"Export check, max |numpy - JAX| action: "
                     f"{report['export_check']['max_abs_action_diff']:.1e}.")
    return lines


def sb3(results: List[dict]) -> List[str]:
    rows = []
    for r in results:
        d = read(r, "result.json")
        last = d["curve"][-1] if d["curve"] else {}
        met = d["seconds_to_band"] is not None
        rows.append([d["observation"], str(d["envs"]),
                     thousands(d["steps_to_band"]) if met else "-",
                     duration(d["seconds_to_band"]) if met else "not in "
                     + duration(d["command_wall_s"]),
                     duration(d["seconds_to_band_without_scoring"]) if met else "-",
                     " / ".join(n3(last[p]) for p in ("planar", "curved")) if last else "-"])
    return (["Stable-Baselines3's PPO on the twin (`bench/sb3_baseline.py`: 4 subprocess "
             "environments, 10 passes, a linearly falling step size, VecNormalize), scored "
             "every 30,000 steps on evaluate.py's first episode set as evaluate.py scores it. "
             "The time runs from the command to the first evaluation within 0.2 N on both "
             "parts; SB3's own evaluations are serial, and the column without them is the "
             "figure most favourable to SB3.", ""]
            + table(["observation", "environments", "steps to 0.2 N, both parts",
                     "time to 0.2 N", "without its scoring", "last planar / curved, N"], rows)
            + [""] + each(results, lambda r: []))


def default_evaluation(results: List[dict]) -> List[str]:
    return each(results, lambda r: evaluation_tables(read(r, "eval.json")))


def adaptive(results: List[dict]) -> List[str]:
    lines = ["`python train.py --preset adaptive`: one policy for 300-30,000 N/m, evaluated "
             "by `evaluate.py` in the twin. The worst sweep point per part family, PPO "
             "against the scheduled PI (told the stiffness):", ""]
    rows = []
    for r in results:
        report = read(r, "eval.json")
        twin = [row for row in report["sweep"] if row["engine"] == "twin"]
        cells = []
        for w in report["scenarios"]:
            pts = [row for row in twin if row["workpiece"] == w]
            cells.append(f"{n3(max(p['ppo']['mean_abs_err_n'] for p in pts))} / "
                         f"{n3(max(p['scheduled_pi']['mean_abs_err_n'] for p in pts))}")
        rows.append([r["meta"]["variant"], *cells])
    families = list(read(results[0], "eval.json")["scenarios"])
    lines += table(["variant", *(FAMILY.get(w, w) for w in families)], rows) + [""]
    return lines + each(results, lambda r: [f"**{r['meta']['variant']}**", ""]
                        + evaluation_tables(read(r, "eval.json")))


def throughput(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        rows = [[thousands(row["mjx"]["batch"]), thousands(row["mjx"]["control_steps_per_s"]),
                 thousands(row["c_rollout"]["physics_steps_per_s"]), n3(row["mjx_over_c"])]
                for row in data["rows"]]
        return ([f"**{r['meta']['variant']}** (solver iterations "
                 f"{data.get('solver_iterations', '?')}):", ""]
                + table(["envs", "MJX control steps/s", "C physics steps/s",
                         "MJX / C physics steps"], rows))

    return ["MJX (`vmap(env.step)` over the XLA CPU devices, IK included) against C MuJoCo "
            "(`mujoco.rollout`, physics only) on the same cell:", ""] + each(results, one)


def twin_throughput(results: List[dict]) -> List[str]:
    def best(row):
        return thousands(row["best_episode_steps_per_s"]) if "best_episode_steps_per_s" in row else "-"

    def ratio(row):
        for key in ("twin_over_this", "vs_twin"):
            if key in row:
                value = row[key] if key == "twin_over_this" else 1.0 / row[key]
                return f"{value:.2f}"
        return "-"

    return ["A single twin's figure is its median episode (episodes one after another, one "
            "thread), beside its best; a batch's is the whole batch. The last column is the "
            "twin's rate over the row's, measured in the same run.", ""] + each(
        results, lambda r: table(
            ["engine", "episodes", "control steps/s", "best episode", "twin / row"],
            [[row["engine"], str(row["episodes"]), thousands(row["control_steps_per_s"]),
              best(row), ratio(row)] for row in read(r, "result.json")["rows"]]))


def removal(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        cost = [[f"twin, one episode ({wp})", n3(t["twin_cost_ratio"])]
                for wp, t in data["twin"].items()]
        cost += [[f"BatchTwin, 128 episodes ({wp})", n3(t["batch_twin_cost_ratio"])]
                 for wp, t in data["twin"].items()]
        cost.append([f"MJX, {data['mjx']['on']['batch']} environments (planar)",
                     n3(data["mjx"]["cost_ratio"])])
        agree = [[a["part"], f"{a['rms_over_mean_depth']:.1e}", n3(a["volume_twin_mm3"]),
                  n3(a["volume_mjx_mm3"]), f"{a['twin_volume_over_preston']:.6f}"]
                 for a in data["agreement"]]
        depth = [[wp, c, f"{m['depth_mean_um']:.2f}", n3(m["depth_cv"]),
                  f"{m['gouge_ratio']:.2f}", n3(m["undercut_fraction"]),
                  f"{m['dwell_start_ratio']:.2f}", f"{m['dwell_end_ratio']:.2f}"]
                 for wp, rows in data["classical_depth"].items() for c, m in rows.items()]
        return (["A control period's time with removal on over its time without:", ""]
                + table(["engine", "time ratio"], cost)
                + ["", "MJX against the twin, one zero-dz episode per part family (RMS of the "
                       "grids' difference over the mean depth; volumes in mm^3; the twin's "
                       "volume over k_p sum(F_n v_c dt)):", ""]
                + table(["part", "RMS / mean depth", "volume twin", "volume MJX",
                         "twin / Preston"], agree)
                + ["", "The depth the classical controllers leave, evaluate.py's first episode "
                       "set (steady centre line; target depth = the target force's on flat "
                       "stock):", ""]
                + table(["part", "controller", "mean depth um", "CV", "max / target",
                         "under 80 %", "dwell start", "dwell end"], depth))

    return ["The removal model: [removal.md](removal.md).", ""] + each(results, one)


def removal_preset(results: List[dict]) -> List[str]:
    def row(label, m):
        r = m["removal"]
        return [label, n3(m["mean_abs_err_n"]), f"{r['depth_mean_um']:.2f}", n3(r["depth_cv"]),
                f"{r['gouge_ratio']:.2f}", f"{r['peak_ratio']:.2f}",
                f"{r['dwell_start_ratio']:.2f}", f"{r['dwell_end_ratio']:.2f}"]

    def one(r):
        times = read(r, "result.json")
        report = read(r, "eval.json")
        header = ["part, controller", "mean abs F err N", "mean depth um", "CV", "max / h*",
                  "peak / h*", "dwell start", "dwell end"]
        lines = [f"`train.py --preset removal`, cold: {duration(times['train_command_wall_s'])}."
                 " evaluate.py's first episode set, removal on, the target depth "
                 f"{next(iter(next(iter(report['scenarios'].values())).values()))['removal']['target_depth_um']:.2f} um:", ""]
        lines += table(header, [row(f"{wp}, {c}", m) for wp, rows in report["scenarios"].items()
                                for c, m in rows.items()])
        sweep = [x for x in report["sweep"] if x["engine"] == "twin"]
        if sweep:
            lines += ["", "The sweep's episodes (twin), by stiffness:", ""]
            lines += table(["part, controller, N/m"] + header[1:],
                           [row(f"{x['workpiece']}, {c}, {x['stiffness_n_per_m']:.0f}", x[c])
                            for x in sweep for c in (*CONSTANT_FORCE, "ppo") if c in x])
            lines += depth_goals(sweep)
        return lines

    def depth_goals(sweep):
        """The removal policy against the depth goals, on the sweep's rows at each stiffness."""
        rows = []
        for x in sweep:
            if x["workpiece"] not in ("curved", "procedural"):
                continue
            g = removal_metrics.depth_goals({c: x[c]["removal"] for c in (*CONSTANT_FORCE, "ppo")
                                             if c in x})
            met = [g["cv_met"], g["peak_met"], g["dwell_met"]]
            rows.append([f"{x['workpiece']}, {x['stiffness_n_per_m']:.0f}",
                         # two significant figures: the curved part's CVs are a few thousandths
                         f"{g['depth_cv']:.2g} (<= {g['depth_cv_limit']:.2g})",
                         f"{g['peak_ratio']:.2f}",
                         f"{g['dwell_start_ratio']:.2f} / {g['dwell_end_ratio']:.2f}",
                         "met" if g["met"] else "missed: " + ", ".join(
                             name for name, ok in zip(("CV", "peak", "dwell"), met) if not ok)])
        return (["", "The removal policy against the depth goals, on the sweep's episodes: the "
                     "centre line's CV at most 3 % and at most half the best constant-force "
                     "controller's (the PIs, and the compared force policy where there is one), "
                     "no point "
                     "deeper than 1.2 h* (the worst episode), both ends' deepest points within "
                     "10 % of the steady depth, either way:", ""]
                + table(["part, N/m", "CV (goal)", "peak / h*", "dwell start / end",
                         "verdict"], rows))

    return ["The removal preset ([removal.md](removal.md#grinding-to-depth)) against no "
            "control, the fixed and scheduled PI at the target force and, where the row says "
            "compared, the default run's force policy (`evaluate.py --compare-policy`). Each "
            "result uses its "
            "own run's cell (its start and observation); a policy that aims at the force for "
            "the depth is off the target force by design, so its force error is large:", ""
            ] + each(results, one)


def feed_scheduled_force(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        offset = data["cell"].get("initial_offset_range_m")
        start = ("every episode starting on the taught contact" if offset == 0.0
                 else "the randomised start")
        rows = [[wp, c, n3(m["mean_abs_force_error_n"]), n3(m["depth_cv"]),
                 f"{m['gouge_ratio']:.2f}", f"{m['dwell_start_ratio']:.2f}",
                 f"{m['dwell_end_ratio']:.2f}"]
                for wp, by in data["parts"].items() for c, m in by.items()]
        return ([f"{data['episodes']} episodes per part, {start}, the floor "
                 f"{data['floor']:g} x F_target:", ""]
                + table(["part", "controller", "mean abs F err N", "CV", "max / h*",
                         "dwell start", "dwell end"], rows))

    return ["The PI at a constant target (pi) against the PI whose target follows the feed so "
            "that the Hertz depth stays the target's (feed_pi), on the removal preset's cell "
            "(`bench/feed_scheduled_force.py`'s docstring has the schedule):", ""] + each(
                results, one)


def arm_transfer(results: List[dict]) -> List[str]:
    def cells(m):
        return [n3(m["ppo"]["mean_abs_err_n"]), n3(m["pi"]["mean_abs_err_n"]),
                n3(m["none"]["mean_abs_err_n"]), f"{m['ppo']['terminated_frac']:.2f}",
                f"{m['ppo']['mean_abs_ddz_um']:.1f}"]

    def one(r):
        data = read(r, "transfer.json")
        header = ["PPO N", "PI N", "none N", "PPO safety stops", "PPO mean abs ddz um"]
        nominal = [[trained, judged, part] + cells(m) for trained, row in data.items()
                   for judged in ("panda", "ur5e") if judged in row
                   for part, m in row[judged]["nominal"].items()]
        sweep = [[trained, judged, f"{x['workpiece']}, {x['stiffness_n_per_m']:.0f}"] + cells(x)
                 for trained, row in data.items() for judged in ("panda", "ur5e")
                 if judged in row for x in row[judged]["sweep"]]
        return (["evaluate.py's first episode set on each arm as built (mean abs force error; "
                 "safety stops: the fraction of episodes the safety limit ended):", ""]
                + table(["trained on", "judged on", "part"] + header, nominal)
                + ["", "The sweep's episodes by stiffness (N/m):", ""]
                + table(["trained on", "judged on", "part, N/m"] + header, sweep))

    return ["Policies trained with the default run's settings on one arm, or on the "
            "Panda-like arm with randomised servo gains and joint damping "
            "([robots.md](robots.md)), judged in the twin on both built-in arms:", ""] + each(
                results, one)


def user_arm(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        rows = [[part, n3(data["quality_bar"][part]["ppo_mean_abs_err_n"]), n3(t["ppo"]),
                 n3(t["pi"]), n3(t["none"])] for part, t in data["twin_mean_abs_err_n"].items()]
        return ([f"`{data['mjcf']}` (in the data folder), `{' '.join(data['flags'])}`: trained "
                 f"in {duration(data['train_command_wall_s'])}; the default run's bar "
                 f"{'met' if data['met'] else 'missed'}.", ""]
                + table(["part", "MJX summary PPO N", "twin PPO N", "twin PI N", "twin none N"],
                        rows))

    return ["A user's MJCF arm that no test uses, through `train.py --env.robot.mjcf` and "
            "`evaluate.py` (mean abs force error on evaluate.py's first episode set):", ""] + \
        each(results, one)


def raster(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "raster.json")
        rows = [[wp, c, f"{m['passes']}", f"{m['stepover_mm']:.2f}", f"{m['depth_mean_um']:.2f}",
                 f"{m['expected_depth_um']:.2f}", n3(m["depth_cv"]), f"{m['max_over_mean']:.2f}",
                 f"{m['min_over_mean']:.2f}"] for wp, row in data.items() for c, m in row.items()]
        return table(["part", "controller", "passes", "stepover mm", "mean depth um",
                      "expected um", "CV", "max / mean", "min / mean"], rows)

    return ["A raster of passes, the depth grid carried from pass to pass "
            "([removal.md](removal.md#several-passes)):", ""] + each(results, one)


def step_levers(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        rows = [[row["variant"], thousands(row["control_steps_per_s"]),
                 f"{row['speed_up']:.2f}",
                 " / ".join(f"{v:.3f}" for v in row["calibration_ratio"].values()),
                 f"{row['curved_rms_n']:.3f}"] for row in data["rows"]]
        return ([f"**{r['meta']['variant']}** (base: {data.get('base', 'original')}):", ""]
                + table(["variant", "control steps/s", "speed-up",
                         "force / (k x indentation)", "MJX vs twin, N"], rows))

    return ["Levers on the cost of one MJX step, each checked for the physics (calibration at "
            "300 / 3,000 / 30,000 N/m in the twin; MJX against the twin, RMS normal force on "
            "a curved episode):", ""] + each(results, one)


def multiprocess(results: List[dict]) -> List[str]:
    return each(results, lambda r: table(
        ["check", "passed"], [[k.replace("_", " "), "yes" if v else "NO"]
                              for k, v in read(r, "result.json")["checks"].items()]))


def pi_schedule(results: List[dict]) -> List[str]:
    return ["The stiffness-scheduled PI's gains, tuned per band in the twin:", ""] + each(
        results, lambda r: table(
            ["band, N/m", "kp", "ki", "tuning error, N"],
            [[f"{thousands(b['low_n_per_m'])}-{thousands(b['high_n_per_m'])}",
              str(b["best"]["kp"]), str(b["best"]["ki"]), n3(b["best_mean_abs_err_n"])]
             for b in read(r, "result.json")["bands"]]))


def predictability(results: List[dict]) -> List[str]:
    def one(r):
        points = read(r, "result.json")["points"]
        delays = sorted(k for k in next(iter(points.values())) if k.startswith("delay_"))
        rows = []
        for name, p in points.items():
            wp, k = name.split("@")
            rows.append([f"{FAMILY.get(wp, wp)}, {thousands(float(k))} N/m",
                         f"{p['push_peak_to_peak_n']:.1f}"]
                        + [n3(p[d]["mean_abs_err_n"]) for d in delays])
        return table(["part", "push, peak to peak, N", *(d.replace("_", " ") for d in delays)],
                     rows)

    return ["How well the part's push can be known where each dz acts (the least-squares "
            "linear predictor, plus the sensor's true bias and drift): mean \\|F - F_target\\| "
            "(N) by sensor delay in control periods. A reference for the bars, not a bound.",
            ""] + each(results, one)


def command_smoothness(results: List[dict]) -> List[str]:
    def one(r):
        rows = read(r, "result.json")["rows"]
        names = list(dict.fromkeys(_controller_name(row) for row in rows))
        cells: Dict[tuple, Dict[str, str]] = {}
        for row in rows:
            key = (FAMILY.get(row["workpiece"], row["workpiece"]), row["stiffness_n_per_m"])
            cells.setdefault(key, {})[_controller_name(row)] = (
                f"{n3(row['mean_abs_err_n'])} N, {row['mean_abs_ddz_um']:.1f} um")
        return table(["part, N/m", *names],
                     [[f"{part}, {thousands(k)}"] + [c.get(n, "-") for n in names]
                      for (part, k), c in cells.items()])

    return ["The force error (N) and how much the press changes between control periods "
            "(mean \\|dz_t - dz_(t-1)\\| after settling, um), per controller:", ""] + each(
                results, one)


def _controller_name(row: dict) -> str:
    """A row's controller; a policy is named by its run directory."""
    name = row["controller"]
    return os.path.basename(os.path.dirname(name)) if name.endswith(".npz") else name


def test_suite(results: List[dict]) -> List[str]:
    rows = []
    for r in results:
        data = read(r, "result.json")
        rows.append([r["meta"]["variant"], f"`{r['meta']['command']}`", str(data["passed"]),
                     str(data.get("deselected", 0)), duration(data["wall_s"])])
    return (["The suite's own time, on a fresh clone (`bash .ci/run` installs into a new "
             "virtual environment first) and the fast tier:", ""]
            + table(["tier", "command", "passed", "left out", "wall"], rows) + [""]
            + each(results, lambda r: []))


def generic(results: List[dict]) -> List[str]:
    return each(results, lambda r: [])


def depth_pi(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        controllers = list(next(iter(next(iter(data["parts"].values())).values())))
        rows = [[wp, stiffness] + [f"{n3(by[c]['depth_cv'])} ({by[c]['peak_ratio']:.2f})"
                                   for c in controllers]
                for wp, by_k in data["parts"].items() for stiffness, by in by_k.items()]
        return ([f"{data['episodes_per_point']} sweep episodes per part and stiffness; the "
                 "centre-line depth's CV, and in brackets the deepest point over h*:", ""]
                + table(["part", "N/m"] + controllers, rows))

    return ["Classical controllers on the removal preset's cell and evaluate.py's sweep "
            "episodes: the PIs at the constant target, and the scheduled PI tracking the force "
            "for the depth F* that the removal policy observes, its gains times 0.5-4 "
            "(depth_pi_x<scale>, `bench/depth_pi.py`'s docstring). The removal policy's rows "
            "on the same episodes are in [Grinding to depth](#grinding-to-depth):", ""] + each(
                results, one)


def checkpoint_depth(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        keys = list(data["checkpoints"][0]["sweep"])
        depth = all("depth_cv" in c["validation"] for c in data["checkpoints"])
        rows = [[f"{c['step']:,d}" + (" (exported)" if c["step"] == data["exported_step"]
                                      else ""),
                 f"{c['validation']['reward']:.2f}"]
                # two significant figures: the curved part's CVs are a few thousandths
                + ([f"{c['validation']['depth_cv']:#.2g}"] if depth else [])
                + [f"{c['sweep'][k]['depth_cv']:#.2g}" for k in keys] for c in data["checkpoints"]]
        names = {"depth_cv": "the part's own validation depth CV",
                 "overall_depth_cv": "the geometric mean over the parts",
                 "reward": "the validation reward"}
        agreement = [f"{k} N/m: " + ", ".join(f"{names[n]} {a[n]:.2f}" for n in names if n in a)
                     for k, a in data.get("rank_agreement", {}).items()]
        return [f"`{data['run_dir']}`:", ""] + table(
            ["checkpoint step", "validation reward"] + (["validation depth CV"] if depth else [])
            + [f"CV {k} N/m" for k in keys], rows) + (
            ["", "How the validation figures rank the checkpoints against the sweep's CV "
             "(Spearman, 1 the same order): " + "; ".join(agreement) + "."] if agreement else [])

    return ["Every checkpoint of a removal run on evaluate.py's sweep episodes (twin), beside "
            "its validation figures: the reward and, where recorded, the validation passes' "
            "depth CV (the geometric mean over the parts), the two figures "
            "`--ppo.export_metric` can pick the exported checkpoint by "
            "(`bench/checkpoint_depth.py`):", ""] + each(results, one)


def depth_profile(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "result.json")
        later = next(iter(next(iter(data["parts"].values())).values()))
        widths = list(next(iter(later.values()))["cv_from_later_start"])
        split = "cv_if_force_for_depth_held" in next(iter(later.values()))  # recorded since
        rows = [[FAMILY.get(wp, wp), k, c, f"{m['zone_mm']:.2f}"]
                + [f"{m['cv_from_later_start'][w]:.4f}" for w in widths]
                + [f"{m['landing_arc_mm']['mean']:.2f} / {m['landing_arc_mm']['max']:.2f}",
                   f"{m['landing_cv_spearman']:.2f}"]
                + ([f"{m['cv_if_force_for_depth_held']:.4f}",
                    f"{m['cv_of_force_over_force_for_depth']:.4f}"] if split else [])
                for wp, by_k in data["parts"].items() for k, by_c in by_k.items()
                for c, m in by_c.items()]
        return ([f"`{data['policy']}` on {data['episodes_per_point']} sweep episodes per "
                 "stiffness (twin):", ""]
                + table(["part", "N/m", "controller", "start zone mm"]
                        + [f"CV, window {w} mm later" for w in widths]
                        + ["landing mm (mean / latest)", "landing-CV rank corr."]
                        + (["CV if F* held", "CV of (F / F*)^(2/3)"] if split else []), rows))

    return ["Where a removal policy's centre-line depth CV comes from (`bench/depth_profile.py`):"
            " the CV of evaluate.py's steady window and of that window started later, where "
            "each pass's head first pressed with 10 % of the target force (its landing), and "
            "the rank correlation over the episodes between the landing and the CV; where "
            "recorded, the CV the force for the depth F* would leave held exactly (the depth "
            "over (F / F*)^(2/3)) and the CV of (F / F*)^(2/3), its tracking:", ""] + each(
                results, one)


def tool_follow(results: List[dict]) -> List[str]:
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


SECTIONS: Dict[str, tuple] = {
    "quality_bar": ("The default run: time to the quality bar", quality_bar),
    "sb3": ("Stable-Baselines3 on the twin", sb3),
    "default_evaluation": ("The default policy in the twin", default_evaluation),
    "adaptive": ("The adaptive preset", adaptive),
    "command_smoothness": ("Smoothness of the press", command_smoothness),
    "pi_schedule": ("The scheduled PI", pi_schedule),
    "predictability": ("What the sensor allows", predictability),
    "throughput": ("Environment throughput", throughput),
    "twin_throughput": ("The twin's throughput", twin_throughput),
    "removal": ("Material removal", removal),
    "removal_preset": ("Grinding to depth", removal_preset),
    "feed_scheduled_force": ("Where the dwell marks come from", feed_scheduled_force),
    "depth_pi": ("A PI given the force for the depth", depth_pi),
    "checkpoint_depth": ("The depth along a removal run", checkpoint_depth),
    "depth_profile": ("Where the depth's CV comes from", depth_profile),
    "raster": ("Several passes", raster),
    "arm_transfer": ("Transfer across arms", arm_transfer),
    "user_arm": ("A user's arm", user_arm),
    "tool_follow": ("The tool along the part's normal", tool_follow),
    "step_levers": ("The step's levers", step_levers),
    "multiprocess": ("Several processes, one run", multiprocess),
    "test_suite": ("The test suite", test_suite),
}
"""Benchmark -> (section title, renderer of its current variants), in page order."""


# ---------------------------------------------------------------------------------------------
# THE PAGES


def results_page(results: List[dict]) -> str:
    current: Dict[str, List[dict]] = {}
    for r in results:
        if r["meta"]["status"] == "current":
            current.setdefault(r["meta"]["benchmark"], []).append(r)
    lines = ["# Results", "",
             "Generated by `python bench/report.py` from `bench/results/`: do not edit. Each "
             "section is one benchmark's current results, with the command that made them, "
             "the date, the commit and the machine. What was tried and dropped is in "
             "[experiments.md](experiments.md). Machines are shared and noisy: compare "
             "ratios measured in one run, not absolute times from different ones.", ""]
    order = [b for b in SECTIONS if b in current] + sorted(set(current) - set(SECTIONS))
    lines += [f"- [{SECTIONS.get(b, (b,))[0]}](#{anchor(SECTIONS.get(b, (b,))[0])})"
              for b in order] + [""]
    for b in order:
        title, render = SECTIONS.get(b, (b, generic))
        lines += [f"## {title}", ""] + render(current[b]) + [""]
    return re.sub(r"\n{3,}", "\n\n", "\n".join(lines)).rstrip() + "\n"


def shown_command(meta: dict) -> str:
    """The command of a dropped variant as the experiments page shows it. A variant whose code
    was never committed (meta "code_in_repository": false) shows its command as run, without
    "python", so no one takes it for one this tree can run (the docs' tests run every one)."""
    if meta.get("code_in_repository", True):
        return f"`{meta['command']}`"
    return f"run on code not in the repository: `{meta['command'].removeprefix('python ')}`"


def experiments_page(results: List[dict]) -> str:
    lines = ["# Experiments", "",
             "Generated by `python bench/report.py` from `bench/results/`: do not edit. One "
             "line per variant that was measured and not kept (dropped) or replaced by a "
             "later measurement (superseded), with its conclusion and its data. The current "
             "results are in [results.md](results.md).", ""]
    by_bench: Dict[str, List[dict]] = {}
    for r in results:
        if r["meta"]["status"] != "current":
            by_bench.setdefault(r["meta"]["benchmark"], []).append(r)
    for b in sorted(by_bench, key=lambda b: list(SECTIONS).index(b) if b in SECTIONS else 99):
        lines += [f"## {SECTIONS.get(b, (b,))[0]}", ""]
        for r in sorted(by_bench[b], key=lambda r: r["meta"]["date"]):
            m = r["meta"]
            lines.append(f"- **{m['variant']}** ({m['status']}, {m['date'][:10]}): "
                         f"{m.get('conclusion', '')}. {shown_command(m)}; `{r['dir']}/`")
            if b == "learner_grid":
                lines += [f"  - `{' '.join(row['flags'])}`: summary "
                          f"{row['summary_ppo_mean_abs_err_n']['planar']:.3f} / "
                          f"{row['summary_ppo_mean_abs_err_n']['curved']:.3f} N, "
                          f"{'met' if row['met'] else 'missed'}"
                          for row in read(r, "result.json")["rows"]]
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def anchor(title: str) -> str:
    """GitHub's anchor of a heading."""
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -_")
    return keep.replace(" ", "-")


PAGES: Dict[str, Callable[[List[dict]], str]] = {"results.md": results_page,
                                                 "experiments.md": experiments_page}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if a page differs from what the data gives; write nothing")
    parser.add_argument("--results", default=RESULTS, help="the results folder")
    parser.add_argument("--docs", default=DOCS, help="where the pages go")
    args = parser.parse_args(argv)
    results = load_results(args.results)
    stale = []
    for name, render in PAGES.items():
        text, path = render(results), os.path.join(args.docs, name)
        old = open(path).read() if os.path.exists(path) else None
        if args.check:
            if old != text:
                stale.append(name)
        elif old != text:
            with open(path + ".tmp", "w") as f:
                f.write(text)
            os.replace(path + ".tmp", path)
            print(f"wrote {os.path.relpath(path, ROOT)}")
    if stale:
        print(f"out of date: {', '.join(stale)} (run python bench/report.py)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
