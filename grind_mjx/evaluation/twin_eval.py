"""Evaluation of an exported policy in the C-MuJoCo twin (numpy inference, no JAX here).

`evaluate(policy_path, out_dir, ...)` runs every controller on the same seeded episodes in the
twin (batched on `mujoco.batch`, `grind_mjx.twin.batch_twin`), measures the numpy policy's
latency, asks a child process (`grind_mjx.evaluation.mjx_child`) for the same episodes and the
stiffness sweep in batched MJX and for the export check, and writes report.json, report.md and
the figures.
Everything is written to a temporary directory that replaces `out_dir` only when complete.
"""

from __future__ import annotations

import json
import os
import time
from typing import Dict, List, Optional, Sequence

import numpy as np

from grind_mjx import policy_io
from grind_mjx.control import classical, streams
from grind_mjx.control.classical import CONTROLLERS
from grind_mjx.control.state import EpisodeParams
from grind_mjx.evaluation import (baselines, compared_policy, latency, mcap_log, mjx_child,
                                  plots, removal_metrics)
from grind_mjx.evaluation.policy_config import Scoring, env_config_for, evaluated_cells
from grind_mjx.evaluation.report import markdown
from grind_mjx.task import metrics
from grind_mjx.task.config import MAX_SENSOR_DELAY_STEPS, CellConfig
from grind_mjx.task.overrides import to_jsonable
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

DEFAULT_SWEEP = tuple(float(k) for k in np.geomspace(300.0, 30000.0, 9))
SWEEP_EPISODES = 32
"""Default episodes per stiffness in the sweep and per delay in the delay table (each
controller meets the same ones)."""
SWEEP_ENGINES = ("twin", "mjx")
"""Where every sweep point runs; the other engine confirms the ends and the nominal point."""


def parse_sweep(values: Optional[Sequence[str]]) -> List[float]:
    """`--sweep-stiffness` values: none given = the default 9 log-spaced points; `A:B:N` = N
    log-spaced points from A to B; otherwise a list. Raises ValueError for non-positive or
    non-finite values."""
    if values is None:
        return []
    if len(values) == 0:
        return list(DEFAULT_SWEEP)
    if len(values) == 1 and ":" in values[0]:
        try:
            lo, hi, n = values[0].split(":")
            out = list(np.geomspace(float(lo), float(hi), int(n)))
        except ValueError:
            raise ValueError(f"--sweep-stiffness: range must be LOW:HIGH:COUNT, got {values[0]!r}")
    else:
        try:
            out = [float(v) for v in values]
        except ValueError:
            raise ValueError(f"--sweep-stiffness: values must be numbers, got {list(values)}")
    bad = [v for v in out if not np.isfinite(v) or v <= 0]
    if bad:
        raise ValueError(f"--sweep-stiffness: stiffness values must be finite and > 0 N/m, "
                         f"got {bad}")
    return [float(v) for v in out]


def sweep_episodes(cell: Cell, stiffness: float, seed: int,
                   count: int = SWEEP_EPISODES) -> List[EpisodeParams]:
    """`count` episodes of the "sweep" stream at one stiffness, each starting where a
    controller can hold the force (`streams.at_stiffnesses`)."""
    return streams.at_stiffnesses(cell, [stiffness] * count, "sweep", seed)


def export_check_observations(cells, episode_sets, seed: int, count: int = 1000) -> np.ndarray:
    """`count` observations the policy meets: twin episodes under random dz, all workpieces."""
    rng = np.random.default_rng(seed)
    chunks, total, i = [], 0, 0
    while total < count:
        wp = list(cells)[i % len(cells)]
        twin = Twin(cells[wp], seed=seed + 1 + i)
        params = episode_sets[wp][(i // len(cells)) % len(episode_sets[wp])]
        chunk = twin.rollout(params, rng.uniform(-1, 1, cells[wp].cfg.episode_steps))["obs"]
        chunks.append(chunk)
        total += len(chunk)
        i += 1
    return np.concatenate(chunks)[:count]


def _metrics(force: np.ndarray, params: Sequence[EpisodeParams], cfg: CellConfig,
             scoring: Scoring) -> Dict:
    return metrics.episode_metrics(force, np.array([float(p.target_force_n) for p in params]),
                                   cfg.control_period_s, scoring.settle_s, scoring.band_n)


def twin_metrics(traces: Dict[str, np.ndarray], params: Sequence[EpisodeParams],
                  cfg: CellConfig, scoring: Scoring, cell: Optional[Cell] = None) -> Dict:
    """The force metrics of twin traces (`baselines.run_episode_traces`) of `params`, and how
    smooth the press was (`metrics.command_rate_metrics`: mean and 99th-percentile
    |dz_t - dz_(t-1)|, um); with `cell` and removal grids in the traces, also "removal"
    (`removal_metrics.removal_metrics`)."""
    out = {**_metrics(traces["normal_force_n"], params, cfg, scoring),
           **metrics.command_rate_metrics(traces["action"], cfg.dz_max_m,
                                          cfg.control_period_s, scoring.settle_s)}
    if cell is not None and "removal_depth_m" in traces:
        out["removal"] = removal_metrics.removal_metrics(cell, params, traces)
    return out


def evaluate(policy_path: str, out_dir: str, episodes: int = 32, seed: int = 0,
             workpieces: Optional[Sequence[str]] = None, sweep: Sequence[float] = (),
             sweep_episodes_per_point: int = SWEEP_EPISODES,
             env_cfg: Optional[CellConfig] = None, mjx: bool = True,
             gains: Optional[classical.PIGains] = None,
             sweep_engine: str = "twin", sensor_delays: Sequence[int] = (),
             compare_policy: Optional[str] = None, log=print, log_mcap: bool = False) -> Dict:
    """Runs the evaluation and writes report.json, report.md and figures into `out_dir`;
    with `log_mcap`, also episodes.mcap: each controller's first episode per part, as
    `mcap_log.write_episodes` logs it ("/<part>/<controller>/...").

    `env_cfg` defaults to the cell config the policy was trained on, `workpieces` to those it
    was trained on, the settling time and band to its saved ppo config (`Scoring.of`), `gains`
    to the tuned `PIGains()`. `sweep_engine` runs every sweep point in "twin" (the batched
    C engine; MJX confirms the ends and the nominal point) or "mjx" (the batched MJX rollout;
    the twin confirms). `sensor_delays`: control periods of sensor delay for the delay table
    (at the nominal stiffness, in the twin; none: no table). `compare_policy`: another
    exported policy run beside the others in the twin (its episodes and sweep, not MJX or the
    delay table), reading its own observation (`compared_policy`): "compared" in the report.
    """
    if sweep_engine not in SWEEP_ENGINES:
        raise ValueError(f"--sweep-engine must be one of {list(SWEEP_ENGINES)}, got "
                         f"{sweep_engine!r}")
    bad = [d for d in sensor_delays if not 0 <= int(d) <= MAX_SENSOR_DELAY_STEPS]
    if bad:
        raise ValueError(f"--sensor-delays must be whole control periods in [0, "
                         f"{MAX_SENSOR_DELAY_STEPS}], got {bad}")
    policy = policy_io.load(policy_path)
    cfg = env_config_for(policy, env_cfg)
    scoring = Scoring.of(policy)
    gains = gains or classical.PIGains()
    cells = evaluated_cells(policy, cfg, workpieces)
    compared = compared_policy.load(compare_policy, cells) if compare_policy else None
    return policy_io.atomic_directory(out_dir, lambda tmp: _evaluate(
        policy, policy_path, cfg, cells, tmp, episodes, seed, sweep, mjx, gains, log,
        sweep_episodes_per_point, scoring, sweep_engine, [int(d) for d in sensor_delays],
        compared, log_mcap), prefix=".eval_")


def _evaluate(policy, policy_path, cfg, cells, tmp, episodes, seed, sweep, mjx, gains, log,
              per_point, scoring: Scoring, sweep_engine: str, sensor_delays: List[int],
              compared: Optional[compared_policy.Compared], log_mcap: bool = False):
    report = {"policy": os.path.abspath(policy_path), "episodes": episodes, "seed": seed,
              "settle_s": scoring.settle_s, "band_n": scoring.band_n,
              "pi_gains": {"kp": gains.kp, "ki": gains.ki},
              "env_config": to_jsonable(cfg), "scenarios": {}, "sweep": [], "sim2sim": {},
              "pi_schedule": classical.TUNED_SCHEDULE.to_jsonable(),
              "sweep_episodes_per_point": per_point, "sweep_engine": sweep_engine,
              "wall_s": {}}
    if compared:
        report["compared_policy"] = os.path.abspath(compared.path)
    clock = time.perf_counter()

    def lap(name):  # wall seconds of each phase, into report["wall_s"]
        nonlocal clock
        now = time.perf_counter()
        report["wall_s"][name] = round(now - clock, 1)
        clock = now

    episode_sets, first_traces = {}, {}
    for wp, cell in cells.items():
        params = streams.episode_set(cell, episodes, "evaluation", seed)
        episode_sets[wp] = params
        ctrls = compared_policy.controllers(
            classical.controller_table(cell.cfg, gains, policy, np), cell, wp, compared)
        report["scenarios"][wp], first_traces[wp] = {}, {}
        profiles = {}
        for name, (run_cell, act) in ctrls.items():
            traces = baselines.run_episode_traces(run_cell, act, params, seed)
            report["scenarios"][wp][name] = twin_metrics(traces, params, cell.cfg, scoring,
                                                         cell)
            # each controller's own twin: its first episode meets the same sensor noise
            first_traces[wp][name] = Twin(run_cell, seed=seed).rollout(
                params[0], baselines.stateful(act, params[0]))
            if "removal_depth_m" in traces:
                profiles[name] = removal_metrics.first_episode(cell, params[0], traces, name)
        if profiles:
            plots.removal_plot(
                {c: p[0] for c, p in profiles.items()}, profiles["ppo"][1],
                removal_metrics.target_depth_m(cell, params[0]) * 1e6,
                os.path.join(tmp, f"removal_{wp}.png"), f"{wp}: depth after one pass")
        log(f"{wp}: twin mean|F-Ft| " + ", ".join(
            f"{c} {m['mean_abs_err_n']:.3f} N" for c, m in report["scenarios"][wp].items()))
    obs = export_check_observations(cells, episode_sets, seed)
    onnx_path = os.path.join(policy.directory, "policy.onnx") if policy.directory else None
    report["inference_latency_us"] = latency.latency_us(policy, obs, onnx_path=onnx_path)
    lap("twin_episodes")

    # The sweep: every point in the primary engine, the ends and the nominal point also in
    # the other one (the agreement check).
    confirm = _confirmed_points(sweep, cfg.stiffness_nominal_n_per_m) if sweep else []
    mjx_points = sweep if sweep_engine == "mjx" else confirm
    twin_points = confirm if sweep_engine == "mjx" else sweep
    sweep_sets = {w: [p for k in mjx_points for p in sweep_episodes(cell, k, seed, per_point)]
                  for w, cell in cells.items()} if mjx else {w: [] for w in cells}
    # The MJX child compiles (single-threaded, most of its time on a CPU) while this process
    # runs the twin's sweep on mujoco.batch: the two overlap instead of following each other.
    child = mjx_child.start(policy_path, cfg, episode_sets, sweep_sets, per_point, obs, seed, gains,
                       tmp) if mjx else None
    try:
        if sweep:
            report["sweep"] += twin_sweep(cells, twin_points, policy, gains, per_point, seed,
                                          scoring, compared)
            lap("twin_sweep")
        if sensor_delays:
            report["sensor_delay"] = delay_table(cells, policy, gains, sensor_delays, per_point,
                                                 seed, scoring)
            lap("twin_delay")
    except BaseException:
        if child:
            child[0].kill()  # nothing of it is wanted any more
            child[0].wait()
        raise
    if child:
        mjx_result = mjx_child.finish(child)
        lap("mjx_after_twin")  # what the MJX child took beyond the twin's work beside it
        report["export_check"] = mjx_result["export_check"]
        for wp in cells:
            m = mjx_result["workpieces"][wp]
            report["sim2sim"][wp] = {}
            removal_figures = m.get("removal")  # present with removal on
            for name in CONTROLLERS:
                mjx_metrics = _metrics(np.asarray(m["episodes"][name], float), episode_sets[wp],
                                       cells[wp].cfg, scoring)
                twin_scenario = report["scenarios"][wp][name]
                gap = {k: _rel_gap(mjx_metrics[k], twin_scenario[k]) for k in mjx_metrics}
                if removal_figures:
                    mjx_metrics["removal"] = removal_figures["episodes"][name]
                    gap["depth_mean_um"] = _rel_gap(mjx_metrics["removal"]["depth_mean_um"],
                                                    twin_scenario["removal"]["depth_mean_um"])
                report["sim2sim"][wp][name] = {"mjx": mjx_metrics, "rel_gap": gap}
            report["sim2sim"][wp]["mean_abs_err_rel_gap"] = report["sim2sim"][wp]["ppo"][
                "rel_gap"]["mean_abs_err_n"]
            report["sweep"] += _sweep_rows(
                mjx_points, "mjx", wp, per_point,
                lambda c, sl: _mjx_sweep_metrics(m, c, sl, sweep_sets[wp], cells[wp].cfg,
                                                 scoring, per_point))
    if sweep:
        engine = sweep_engine if mjx else "twin"
        families = {}
        for wp in cells:
            pts = sorted((r for r in report["sweep"] if r["workpiece"] == wp
                          and r["engine"] == engine), key=lambda r: r["stiffness_n_per_m"])
            families[wp] = ([r["stiffness_n_per_m"] for r in pts],
                            {c: [r[c]["mean_abs_err_n"] for r in pts] for c in CONTROLLERS})
        plots.sweep_plot(families, os.path.join(tmp, "sweep.png"), engine)
    wrench_traces = {wp: {c: t["wrench"] for c, t in by.items()} for wp, by in first_traces.items()}
    for wp in cells:
        plots.force_traces({wp: wrench_traces[wp]}, cfg.control_period_s,
                           os.path.join(tmp, f"force_traces_{wp}.png"),
                           target_force_n=cfg.target_force_n)
    plots.normal_force_traces(wrench_traces, cfg.control_period_s,
                              os.path.join(tmp, "normal_force.png"), cfg.target_force_n)
    if log_mcap:
        mcap_log.write_episodes(os.path.join(tmp, "episodes.mcap"),
                                {f"{wp}/{c}": (t, episode_sets[wp][0].target_force_n)
                                 for wp, by in first_traces.items() for c, t in by.items()},
                                cfg.control_period_s, cfg.episode_steps)
    with open(os.path.join(tmp, "report.json"), "w") as f:
        json.dump(report, f, indent=2)
    with open(os.path.join(tmp, "report.md"), "w") as f:
        f.write(markdown(report))
    return report


def twin_sweep(cells, stiffness: Sequence[float], policy, gains, count: int, seed: int,
               scoring: Scoring,
               compared: Optional[compared_policy.Compared] = None) -> List[Dict]:
    """Every controller (and the `compared` policy, if given) on `count` sweep episodes at
    each stiffness (N/m) of every cell's part, in the twin: rows {stiffness_n_per_m, engine
    "twin", workpiece, <controller>}."""
    rows = []
    for wp, cell in cells.items():
        ctrls = compared_policy.controllers(
            classical.controller_table(cell.cfg, gains, policy, np), cell, wp, compared)
        params = [p for k in stiffness for p in sweep_episodes(cell, k, seed, count)]
        traces = {c: baselines.run_episode_traces(run_cell, act, params, seed)
                  for c, (run_cell, act) in ctrls.items()}
        rows += _sweep_rows(stiffness, "twin", wp, count, lambda c, sl: twin_metrics(
            {key: v[sl] for key, v in traces[c].items()}, params[sl], cell.cfg, scoring, cell),
            list(ctrls))
    return rows


def delay_table(cells, policy, gains, delays: Sequence[int], count: int, seed: int,
                scoring: Scoring) -> List[Dict]:
    """Every controller at each sensor delay (control periods), at the nominal stiffness, in
    the twin: rows {workpiece, delay_steps, <controller>: metrics}. The episodes are the
    sweep's at the nominal point with their delay set, so each delay meets the same ones."""
    rows = []
    for wp, cell in cells.items():
        ctrls = classical.controller_table(cell.cfg, gains, policy, np)
        base = sweep_episodes(cell, cell.cfg.stiffness_nominal_n_per_m, seed, count)
        for d in delays:
            params = [p._replace(sensor_delay_steps=int(d)) for p in base]
            row = {"workpiece": wp, "delay_steps": int(d)}
            for c in CONTROLLERS:
                row[c] = twin_metrics(baselines.run_episode_traces(cell, ctrls[c], params, seed),
                                       params, cell.cfg, scoring)
            rows.append(row)
    return rows


def _mjx_sweep_metrics(result: Dict, controller: str, sl: slice, params, cfg: CellConfig,
                       scoring: Scoring, per_point: int) -> Dict:
    """One MJX sweep point's figures for one controller, from the child's `result` for a
    part: the force metrics of the point's slice `sl` of the sweep episodes `params`, and
    with removal on its removal figures (the child computes them beside the grids)."""
    out = _metrics(np.asarray(result["sweep"][controller], float)[sl], params[sl], cfg, scoring)
    if result.get("removal"):
        out["removal"] = result["removal"]["sweep"][controller][sl.start // per_point]
    return out


def _rel_gap(a: float, b: float) -> float:
    return float(abs(a - b) / max(abs(b), 1e-9))


def _confirmed_points(sweep: Sequence[float], nominal: float) -> List[float]:
    s = sorted(sweep)
    near = min(s, key=lambda k: abs(np.log(k / nominal)))
    return sorted({s[0], near, s[-1]})


def _sweep_rows(stiffness, engine, wp, per_point, measure,
                controllers: Sequence[str] = CONTROLLERS) -> List[Dict]:
    """One row per stiffness (N/m): {stiffness_n_per_m, engine, workpiece, <controller>:
    measure(controller, slice of that point's `per_point` episodes)} for each `controllers`."""
    rows = []
    for i, k in enumerate(stiffness):
        sl = slice(i * per_point, (i + 1) * per_point)
        row = {"stiffness_n_per_m": float(k), "engine": engine, "workpiece": wp}
        row.update({c: measure(c, sl) for c in controllers})
        rows.append(row)
    return rows


