"""The force for the depth (`grind_mjx.control.depth_schedule`): F* on flat stock, on the
curved part's known radius, at rest, for a depth asked; and that a pass at F* leaves the depth
asked where the constant force does not, at any stiffness and on random parts."""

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
    params = grind_mjx.sample_params(curved, 0)
    force, head = schedule(curved, params)
    # a cylinder of known radius: the convex part's smaller patch, and its contact slower by
    # 1 + L / radius, L the head centre's height over the undeformed part (the mount deflects)
    lift = head - 10.0 * (1 + head / CURVED_RADIUS_M) ** -2 / float(params.stiffness_n_per_m)
    expected = 10.0 * (1 + head / CURVED_RADIUS_M) ** -0.5 * (1 + lift / CURVED_RADIUS_M) ** -1.5
    np.testing.assert_allclose(force[cruise], expected, rtol=2e-3)
    # a softer part deflects further, so its contact slows less and F* is higher
    soft, _ = schedule(curved, params._replace(stiffness_n_per_m=1000.0))
    stiff, _ = schedule(curved, params._replace(stiffness_n_per_m=4000.0))
    assert soft[100] > stiff[100] * 1.02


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


def pi_passes(part, stiffness_n_per_m, seed=0):
    """{"constant", "scheduled"}: (cell, params, twin trace) of one pass on `part` at
    `stiffness_n_per_m` under a PI holding 10 N, and one tracking F* (the force read from the
    observation, as a policy would)."""
    from grind_mjx.control import classical

    cell = Cell.build(part, reteach_per_stiffness=True, initial_offset_range_m=0.0,
                      stiffness_range_n_per_m=(stiffness_n_per_m, stiffness_n_per_m), **RAMPED)
    params = grind_mjx.sample_params(cell, seed)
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

        out[name] = cell, params, Twin(cell).rollout(params, act)
    return out


def pass_metrics(cell, params, trace):
    """`episode_removal_metrics` of one twin trace."""
    return removal_metrics.episode_removal_metrics(
        cell, params, trace["removal_depth_m"], trace["removal_origin_xy_m"],
        float(trace["removal_cell_m"]), float(trace["removed_volume_m3"]))


def curved_pass_depths(stiffness_n_per_m):
    """`pass_metrics` of `pi_passes` on the curved part."""
    return {name: pass_metrics(*run) for name, run in pi_passes("curved",
                                                                 stiffness_n_per_m).items()}


def test_tracking_the_force_for_the_depth_evens_the_groove_where_a_constant_force_does_not():
    """On the curved part a pass at constant 10 N leaves about 1.1 h*, deeper on a stiffer
    part (the head's centre rides higher over it, so the contact slows more); the same head
    tracking F* leaves h* within 3 % at 1,000, 2,000 and 4,000 N/m, and at the nominal
    stiffness the end's dwell mark drops (on the softest the PI lags the feed's ramp down)."""
    passes = {k: curved_pass_depths(k) for k in (1000.0, 2000.0, 4000.0)}
    for out in passes.values():
        h_star = out["constant"]["target_depth_um"]
        assert out["constant"]["depth_mean_um"] > 1.07 * h_star
        assert out["scheduled"]["depth_mean_um"] == pytest.approx(h_star, rel=0.03)
    nominal = passes[2000.0]
    assert nominal["scheduled"]["dwell_end_ratio"] < nominal["constant"]["dwell_end_ratio"] - 0.1
    # the stiffness moves the constant force's depth, and F* takes that out

    def shift(name):
        return passes[4000.0][name]["depth_mean_um"] / passes[1000.0][name]["depth_mean_um"]

    assert shift("constant") > 1.03
    assert abs(shift("scheduled") - 1.0) < 0.2 * (shift("constant") - 1.0)


def test_on_random_parts_the_force_for_the_depth_held_exactly_leaves_an_even_groove():
    """On three random parts a constant 10 N leaves the centre-line depth with a CV over 0.1.
    The depth over (F / F*)^(2/3), what F* held exactly would leave, varies by under 2 %: F*
    takes the curvature where the head touches and the head centre's height over the part,
    which sets how fast the contact moves. A PI tracking F* halves the CV."""
    for seed in (0, 1, 2):
        passes = pi_passes("procedural", 2000.0, seed)
        cell, params, trace = passes["scheduled"]
        arcs, depth = removal_metrics.centre_line(
            cell, params, trace["removal_depth_m"], trace["removal_origin_xy_m"],
            float(trace["removal_cell_m"]))
        steady = removal_metrics.steady_window(cell, params, arcs)
        held = (depth / removal_metrics.tracked_fraction(cell, params, trace["normal_force_n"],
                                                         arcs))[steady]
        constant = pass_metrics(*passes["constant"])["depth_cv"]
        assert constant > 0.1
        assert np.std(held) / np.mean(held) < 0.02
        assert pass_metrics(cell, params, trace)["depth_cv"] < 0.5 * constant


def test_the_schedule_needs_removal():
    with pytest.raises(ValueError, match="removal.schedule_force needs removal.enabled"):
        Cell.build("planar", **{"removal.schedule_force": True})
