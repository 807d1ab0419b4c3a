"""The force for the depth (`grind_mjx.control.depth_schedule`): F* on flat stock, on the
curved part's known radius, at rest, for a depth asked; and that a pass at F* leaves the depth
asked where the constant force does not."""

import numpy as np
import pytest

import grind_mjx
from grind_mjx.control import depth_schedule, removal
from grind_mjx.evaluation import removal_metrics
from grind_mjx.task.workpieces import CURVED_RADIUS_M
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

from conftest import QUIET, removal_on

RAMPED = {"feed_acceleration_m_per_s2": 0.1, **removal_on(schedule_force=True), **QUIET}


def schedule(cell, params):
    """(F* (T + 2,) N, the cell's head radius m) of one episode, as the twin's reset holds it."""
    twin = Twin(cell)
    twin.reset(params)
    return twin.state.removal.force_target_n, cell.consts.head_radius_m


def test_the_force_for_the_depth_on_flat_and_curved_stock_and_at_rest():
    planar = Cell.build("planar", **RAMPED)
    force, _ = schedule(planar, grind_mjx.sample_params(planar, 0))
    cruise = slice(20, 180)
    np.testing.assert_allclose(force[cruise], planar.cfg.target_force_n, rtol=1e-9)
    np.testing.assert_allclose(force[:3], depth_schedule.FLOOR_FRACTION * 10.0, rtol=1e-9)
    assert np.all(np.diff(force[2:12]) > 0)  # rises with the feed
    curved = Cell.build("curved", **RAMPED)
    force, head = schedule(curved, grind_mjx.sample_params(curved, 0))
    # a cylinder of known radius: the convex part's smaller patch and slower contact
    np.testing.assert_allclose(force[cruise], 10.0 * (1 + head / CURVED_RADIUS_M) ** -2,
                               rtol=2e-3)


def test_a_depth_asked_sets_the_flat_force_by_the_closed_form():
    cell = Cell.build("planar", **RAMPED, **{"removal.target_depth_um": 5.0})
    flat = depth_schedule.flat_force_n(10.0, cell.cfg, cell.consts.head_radius_m, np)
    np.testing.assert_allclose(
        removal.flat_stock_depth_m(flat, cell.cfg, cell.consts.head_radius_m), 5e-6, rtol=1e-9)
    force, _ = schedule(cell, grind_mjx.sample_params(cell, 0))
    np.testing.assert_allclose(force[100], flat, rtol=1e-9)
    assert cell.cfg.observation_layout[-3:] == tuple(f"F_depth[{j}]/F_target" for j in range(3))
    obs = Twin(cell).reset(grind_mjx.sample_params(cell, 0))
    np.testing.assert_allclose(obs[-3:] * 10.0, force[1:4], rtol=1e-6)  # the coming periods


def test_tracking_the_force_for_the_depth_evens_the_groove_where_a_constant_force_does_not():
    """On the curved part a pass at constant 10 N leaves 1.13 h*; the same head tracking F*
    (the force read from the observation, as a policy would) leaves h* within 3 %, and the
    end's dwell mark drops."""
    from grind_mjx.control import classical

    cell = Cell.build("curved", reteach_per_stiffness=True, initial_offset_range_m=0.0,
                      **RAMPED)
    params = grind_mjx.sample_params(cell, 0)._replace(stiffness_n_per_m=2000.0)
    gains, cfg = classical.PIGains(), cell.cfg
    out = {}
    for name, target in (("constant", lambda obs: cfg.target_force_n),
                         ("scheduled", lambda obs: cfg.target_force_n * obs[-3])):
        memory = {"error": 0.0}

        def act(obs):
            error = float(classical.normal_force_from_obs(obs[None], cfg)[0]) - target(obs)
            action = -(gains.kp * (error - memory["error"]) + gains.ki * error)
            memory["error"] = error
            return float(np.clip(action, -1.0, 1.0))

        trace = Twin(cell).rollout(params, act)
        out[name] = removal_metrics.episode_removal_metrics(
            cell, params, trace["removal_depth_m"], trace["removal_origin_xy_m"],
            float(trace["removal_cell_m"]), float(trace["removed_volume_m3"]))
    h_star = out["constant"]["target_depth_um"]
    assert out["constant"]["depth_mean_um"] > 1.1 * h_star
    assert out["scheduled"]["depth_mean_um"] == pytest.approx(h_star, rel=0.03)
    assert out["scheduled"]["dwell_end_ratio"] < out["constant"]["dwell_end_ratio"] - 0.1


def test_the_schedule_needs_removal():
    with pytest.raises(ValueError, match="removal.schedule_force needs removal.enabled"):
        Cell.build("planar", **{"removal.schedule_force": True})
