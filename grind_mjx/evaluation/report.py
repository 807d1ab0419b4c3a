"""report.md: the tables of an evaluation's report.json, for a person to read."""

from __future__ import annotations

from typing import Dict, Optional

from grind_mjx.control.classical import COMPARED, CONTROLLERS
from grind_mjx.evaluation import removal_metrics
from grind_mjx.task import metrics


def markdown(report: Dict) -> str:
    """report.md: the tables of report.json."""
    keys = metrics.METRIC_KEYS + metrics.COMMAND_RATE_KEYS
    lines = [f"# Evaluation of `{report['policy']}`", "",
             f"{report['episodes']} randomised episodes per workpiece (seed {report['seed']}), the "
             f"first {report['settle_s']} s excluded as settling; band +-{report['band_n']} N. "
             f"Engine: plain MuJoCo (the twin), numpy inference. PI gains kp "
             f"{report['pi_gains']['kp']}, ki {report['pi_gains']['ki']}; the scheduled PI's "
             f"per stiffness band: {_schedule_text(report.get('pi_schedule'))}. "
             f"mean_abs_ddz_um / p99_abs_ddz_um: how much dz changed between control periods "
             f"(um), a measure of how smooth the press is."
             + (f" compared: `{report['compared_policy']}`, on the same episodes in the twin, "
                f"reading its own observation." if report.get("compared_policy") else ""), ""]
    for wp, rows in report["scenarios"].items():
        lines += [f"## {wp}", "", "| controller | " + " | ".join(keys) + " |",
                  "|---" * (len(keys) + 1) + "|"]
        for c, m in rows.items():
            lines.append(f"| {c} | " + " | ".join(f"{m[k]:.3f}" if k in m else "-"
                                                    for k in keys) + " |")
        if any("removal" in m for m in rows.values()):
            lines += ["", removal_table(rows)]
        if wp in report.get("sim2sim", {}):
            gap = report["sim2sim"][wp]["mean_abs_err_rel_gap"]
            lines += ["", f"sim2sim (MJX vs twin) relative gap of PPO's mean |F - F_target|: "
                          f"{gap:.1%}"]
        lines.append("")
    if "export_check" in report:
        lines.append(f"Export check: max |numpy - JAX| action over "
                     f"{report['export_check']['observations']} observations: "
                     f"{report['export_check']['max_abs_action_diff']:.2e}")
    lines += [latency_summary(report["inference_latency_us"]), ""]
    if report["sweep"]:
        # the compared policy runs in the twin only: "-" in the other engine's rows
        names = CONTROLLERS + ((COMPARED,) if any(COMPARED in r for r in report["sweep"])
                               else ())
        lines += ["## Stiffness sweep (mean |F - F_target| after settling, N; * = hit the "
                  "safety limit)", "",
                  "| workpiece | engine | stiffness N/m | " + " | ".join(names) + " |",
                  "|---" * (3 + len(names)) + "|"]
        for r in sorted(report["sweep"], key=lambda r: (r["workpiece"], r["engine"],
                                                         r["stiffness_n_per_m"])):
            lines.append(f"| {r['workpiece']} | {r['engine']} | {r['stiffness_n_per_m']:.0f} | "
                         + " | ".join(_cell(r[c]) if c in r else "-" for c in names) + " |")
        lines.append("")
    if report.get("sensor_delay"):
        lines += ["## Sensor delay, at the nominal stiffness (twin; mean |F - F_target|, N)", "",
                  "| workpiece | delay (control periods) | " + " | ".join(CONTROLLERS) + " |",
                  "|---" * (2 + len(CONTROLLERS)) + "|"]
        for r in report["sensor_delay"]:
            lines.append(f"| {r['workpiece']} | {r['delay_steps']} | "
                         + " | ".join(_cell(r[c]) for c in CONTROLLERS) + " |")
    return "\n".join(lines) + "\n"


REMOVAL_COLUMNS = (("depth_mean_um", "mean depth um", ".2f"), ("depth_cv", "CV", ".3f"),
                   ("gouge_ratio", "max / target", ".2f"),
                   ("undercut_fraction", "under 80 %", ".3f"),
                   ("dwell_start_ratio", "dwell start", ".2f"),
                   ("dwell_end_ratio", "dwell end", ".2f"), ("peak_ratio", "peak / target", ".2f"),
                   ("volume_mm3", "volume mm^3", ".3f"))
"""The removal table's columns: (key of `removal_metrics`, heading, format)."""


def removal_table(rows: Dict[str, Dict]) -> str:
    """The depth each controller left on one part (`removal_metrics.removal_metrics`)."""
    target = next(m["removal"]["target_depth_um"] for m in rows.values() if "removal" in m)
    lines = [f"Material removal, the centre line of the steady pass (target depth "
             f"{target:.2f} um, the target force's on flat stock):", "",
             "| controller | " + " | ".join(h for _, h, _ in REMOVAL_COLUMNS) + " |",
             "|---" * (len(REMOVAL_COLUMNS) + 1) + "|"]
    for c, m in rows.items():
        if "removal" in m:
            lines.append(f"| {c} | " + " | ".join(format(m["removal"][k], f)
                                                    for k, _, f in REMOVAL_COLUMNS) + " |")
    if "removal" in rows.get("ppo", {}):
        goals = removal_metrics.depth_goals_of(rows)
        lines += ["", "PPO against the controllers at the target force: "
                  + removal_metrics.goals_text(goals) + "."]
    return "\n".join(lines)


def _schedule_text(schedule: Optional[Dict]) -> str:
    if not schedule:
        return "-"
    edges = ["0", *(f"{e:.0f}" for e in schedule["edges_n_per_m"]), "inf"]
    return ", ".join(f"{lo}-{hi} N/m kp {g['kp']} ki {g['ki']}"
                     for lo, hi, g in zip(edges[:-1], edges[1:], schedule["gains"]))


def _cell(m: Dict) -> str:
    """A table cell: the mean error, starred when an episode hit the safety limit."""
    return f"{m['mean_abs_err_n']:.3f}" + ("*" if m["terminated_frac"] > 0 else "")


def latency_summary(latency_us) -> str:
    """One sentence of `latency.latency_us`'s figures (results older than the float32 path
    hold the reference's figures alone, at the top level)."""
    if "reference" not in latency_us:
        return (f"Numpy inference: median {latency_us['median']:.1f} us, "
                f"p99 {latency_us['p99']:.1f} us.")
    parts = [f"numpy act_one (float32) median {latency_us['median']:.1f} us, "
             f"p99 {latency_us['p99']:.1f} us",
             f"numpy reference (float64) median {latency_us['reference']['median']:.1f} us"]
    if latency_us.get("onnxruntime"):
        parts.append(f"ONNX Runtime (1 thread) median "
                     f"{latency_us['onnxruntime']['median']:.1f} us")
    return "Inference of one observation: " + "; ".join(parts) + "."
