"""The tool along the part's normal in the engines: what following the normal costs per control
period, MJX against the twin on the ridge, and what the compensation of the tool's weight
leaves in free air (with and without the inertial term m a).

    python bench/tool_follow_engines.py [--no-mjx] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import List

import numpy as np

import common  # bench/common.py
from page import duration, each_result, n3, table, thousands
from tool_follow import cell_for

ABOUT = common.About("The tool along the normal in the engines", "following the normal: its cost "
                     "in both engines, MJX against the twin on the ridge, the weight's "
                     "compensation in free air", command="python bench/tool_follow_engines.py",
                     minutes=4)
RIDGE = {"stiffness_n_per_m": 2000.0, "friction": 0.3, "target_force_n": 10.0}


def twin_cost(steps: int = 200) -> dict:
    """Control periods per second of one twin episode on the ridge (the best of three runs:
    the least disturbed by the host's load), vertical and normal."""
    from grind_mjx import control
    from grind_mjx.twin.twin import Twin

    out = {}
    for axis in ("vertical", "normal"):
        twin = Twin(cell_for(axis, {}, ("ridge",)))
        params = control.nominal_params(0)._replace(**RIDGE)

        def episode():
            twin.rollout(params, np.zeros(steps))
            return steps

        out[axis] = max(common.rates(episode, 3))
    return out


def mjx_cost_and_agreement(batch: int = 64, steps: int = 100) -> dict:
    """MJX control periods per second over a batch on the ridge, vertical and normal; and with
    the tool along the normal, MJX's force against the twin's."""
    import jax

    from grind_mjx import control
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout

    out = {"batch": batch, "steps": steps}
    for axis in ("vertical", "normal"):
        cell = cell_for(axis, {}, ("ridge",))
        rollout = jax.jit(jax.vmap(make_rollout(GrindEnv(cell))))
        stacked = control.stack_params(common.evaluation_episodes(cell, batch), np.float32)
        dz = np.zeros((batch, steps), np.float32)
        keys = jax.random.split(jax.random.PRNGKey(0), batch)
        t0 = time.perf_counter()
        jax.block_until_ready(rollout(stacked, dz, keys))
        out[f"{axis}_compile_and_first_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        jax.block_until_ready(rollout(stacked, dz, keys))
        out[f"{axis}_control_steps_per_s"] = batch * steps / (time.perf_counter() - t0)
        if axis == "normal":
            out["mjx_vs_twin"] = agreement(cell, rollout)
    return out


def agreement(cell, rollout) -> list:
    """RMS of MJX's normal force against the twin's, zero and gentle dz, 1,500 and 20,000 N/m."""
    import jax

    from grind_mjx import control
    from grind_mjx.twin.twin import Twin

    rows, rng, t = [], np.random.default_rng(0), np.arange(cell.cfg.episode_steps)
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
            rms = float(np.sqrt(np.mean((np.asarray(trace["normal_force_n"][0])
                                         - twin["normal_force_n"]) ** 2)))
            rows.append({"stiffness_n_per_m": k, "dz": "gentle" if gentle else "zero",
                         "rms_force_diff_n": rms, "rms_over_target": rms / 10.0,
                         "twin_max_tool_normal_angle_deg":
                             float(twin["tool_normal_angle_deg"].max())})
    return rows


def free_air(wp: str, feed_m_per_s: float) -> dict:
    """30 mm off part `wp`, the tool along the normal, at a feed: the compensated force's
    largest and median magnitude (N) after 10 periods, and the same with the inertial term m a
    subtracted (a the tool's mean acceleration over the period from the joints' velocities,
    what a controller has from its encoders); the raw reading's x/y range."""
    import mujoco

    from grind_mjx import control
    from grind_mjx.task.config import CellConfig
    from grind_mjx.task.overrides import with_overrides
    from grind_mjx.twin.cell import Cell
    from grind_mjx.twin.twin import Twin

    cell = Cell.build(wp, with_overrides(CellConfig(), {
        "tool_axis": "normal", "feed_speed_m_per_s": feed_m_per_s, "initial_offset_range_m": 0.0,
        "initial_offset_centre_m": -0.03, "sensor_noise_std_n": 0.0, "sensor_bias_range_n": 0.0}))
    twin = Twin(cell)
    twin.reset(control.nominal_params(0)._replace(offset_m=-0.03, **RIDGE))
    jac = np.zeros((3, twin.model.nv))

    def com_velocity():
        mujoco.mj_jacSubtreeCom(twin.model, twin.data, jac, cell.ids.tool_body)
        return jac @ twin.data.qvel

    before, plain, inertial, raw_xy = com_velocity(), [], [], []
    for _ in range(cell.cfg.episode_steps):
        info = twin.step(0.0)[3]
        now = com_velocity()
        rot = twin.data.site_xmat[cell.ids.ft_site].reshape(3, 3)
        accel, before = (now - before) / cell.cfg.control_period_s, now
        plain.append(np.linalg.norm(info["wrench"][:3]))
        inertial.append(np.linalg.norm(info["wrench"][:3]
                                       - cell.consts.tool_mass_kg * rot.T @ accel))
        raw_xy.append(info["wrench_raw"][:2])
    plain, inertial = np.array(plain[10:]), np.array(inertial[10:])
    return {"max_n": float(plain.max()), "median_n": float(np.median(plain)),
            "max_over_weight": float(plain.max() / (cell.consts.tool_mass_kg
                                                    * control.GRAVITY_M_PER_S2)),
            "with_inertial_term_max_n": float(inertial.max()),
            "with_inertial_term_median_n": float(np.median(inertial)),
            "raw_xy_range_n": float(np.ptp(np.array(raw_xy[10:]), axis=0).max())}


def inertial_share() -> dict:
    """free_air on curved and the ridge at 5 and 20 mm/s, and the ridge path's centripetal
    m v^2 / R at 20 mm/s over the weight."""
    from grind_mjx import control
    from grind_mjx.task import workpieces

    out = {f"{wp}_{feed * 1000:g}mm_s": free_air(wp, feed)
           for wp in ("curved", "ridge") for feed in (0.005, 0.02)}
    radius = workpieces.RIDGE_RADIUS_M + 0.015
    out["ridge_centripetal_over_weight"] = 0.02 ** 2 / radius / control.GRAVITY_M_PER_S2
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--no-mjx", action="store_true", help="skip MJX's cost and agreement")
    parser.add_argument("--out", default=common.default_dir("tool_follow_engines"))
    args = parser.parse_args(argv)
    from grind_mjx import runtime

    runtime.set_xla_flags()  # before JAX starts
    t0 = time.time()
    result = {"twin_control_steps_per_s": twin_cost(), "inertial": inertial_share()}
    if not args.no_mjx:
        result["mjx"] = mjx_cost_and_agreement()
    result["wall_s"] = time.time() - t0
    common.save_result(args.out, result)
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r, data):
        cost = data["twin_control_steps_per_s"]
        lines = [f"One twin episode on the ridge: {thousands(cost['vertical'])} control "
                 f"periods a second with the tool vertical, {thousands(cost['normal'])} "
                 "along the normal."]
        if "mjx" in data:
            m = data["mjx"]
            lines += ["", f"MJX, {m['batch']} episodes of {m['steps']} periods on the ridge: "
                          f"{thousands(m['vertical_control_steps_per_s'])} control periods a "
                          f"second with the tool vertical, "
                          f"{thousands(m['normal_control_steps_per_s'])} along the normal "
                          f"(compiling and the first batch: "
                          f"{duration(m['vertical_compile_and_first_s'])} and "
                          f"{duration(m['normal_compile_and_first_s'])}). MJX against "
                          "the twin on the ridge with the tool along the normal:", ""]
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
        return lines + table(
            ["part, feed", "largest N", "median N", "largest over m g", "with m a: largest N",
             "with m a: median N", "raw x/y range N"],
            [[k.replace("_", ", ").replace("mm, s", "mm/s"), n3(v["max_n"]), n3(v["median_n"]),
              f"{v['max_over_weight']:.3f}", n3(v["with_inertial_term_max_n"]),
              n3(v["with_inertial_term_median_n"]), n3(v["raw_xy_range_n"])]
             for k, v in inertial.items() if isinstance(v, dict)])

    return each_result(results, one)


if __name__ == "__main__":
    sys.exit(main())
