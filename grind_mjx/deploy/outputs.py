"""A deploy run's outputs: deploy.mcap (the loop's log, `mcap_log`) and deploy.json (how it
ended, the force it held, the periods' lateness), written whole or not at all."""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Optional

import numpy as np

from grind_mjx import policy_io
from grind_mjx.deploy.loop import Plan, Result
from grind_mjx.evaluation import mcap_log
from grind_mjx.evaluation.policy_config import Scoring
from grind_mjx.task import metrics

LOG_NAME = "deploy.mcap"
SUMMARY_NAME = "deploy.json"


def lateness_ms(result: Result) -> Dict[str, float]:
    """The periods' lateness (ms): median, 99th percentile and largest."""
    late = np.asarray(result.trace["lateness_s"]) * 1e3
    if late.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"median": float(np.median(late)), "p99": float(np.percentile(late, 99)),
            "max": float(late.max())}


def force_metrics(plan: Plan, normal_force_n: np.ndarray, scoring: Scoring) -> Dict:
    """`metrics.episode_metrics` of one pass's normal force (T,) (N), the periods after a
    stop counting as out of contact."""
    cfg = plan.cfg
    force = np.full((1, cfg.episode_steps), np.nan)
    force[0, :len(normal_force_n)] = normal_force_n[:cfg.episode_steps]
    return metrics.episode_metrics(force, np.array([float(plan.params.target_force_n)]),
                                   cfg.control_period_s, scoring.settle_s, scoring.band_n)


def summary(plan: Plan, result: Result, scoring: Scoring, meta: Dict[str, Any]) -> Dict:
    """deploy.json's content: `meta` (policy, robot, part), the stop, the measured force's
    metrics (`force_metrics` of the loop's own reading) and the lateness."""
    measured = result.trace["normal_force_n"]
    return {**meta, "periods": int(len(measured)), "stop_reason": result.stop_reason,
            "stop_period": result.stop_period, "stop_message": result.stop_message,
            "measured_force": force_metrics(plan, measured, scoring),
            "lateness_ms": lateness_ms(result),
            "tool": {"mass_kg": float(plan.tool_mass_kg),
                     "com_sensor_m": np.asarray(plan.tool_com_sensor_m).tolist()},
            "sensor_delay_steps": int(plan.params.sensor_delay_steps),
            "safety": {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in plan.safety.__dict__.items()}}


def write(out_dir: str, plan: Plan, result: Result, scoring: Scoring, meta: Dict[str, Any],
          part: str, depth: Optional[Dict[str, np.ndarray]] = None) -> Dict:
    """Writes deploy.mcap ("/<part>/deploy/...", with `depth`, a removal's end fields, where
    given) and deploy.json into `out_dir`, which is replaced only once both are written.
    Returns the summary."""
    def fill(tmp):
        trace = {**result.trace, **(depth or {})}
        mcap_log.write_episodes(
            os.path.join(tmp, LOG_NAME),
            {f"{part}/deploy": (trace, float(plan.params.target_force_n), result.stop_message)},
            plan.cfg.control_period_s, plan.cfg.episode_steps)
        report = summary(plan, result, scoring, meta)
        with open(os.path.join(tmp, SUMMARY_NAME), "w") as f:
            json.dump(report, f, indent=2)
        return report

    return policy_io.atomic_directory(out_dir, fill, prefix=".deploy_")
