"""Several passes: a raster of the taught path shifted by a stepover, the removal grid carried
from pass to pass in the twin, and the ground area's figures."""

import numpy as np
import pytest

from conftest import QUIET
from grind_mjx.control import classical, streams
from grind_mjx.control.classical import PIGains
from grind_mjx.evaluation import baselines, raster_eval
from grind_mjx.twin import raster
from grind_mjx.twin.cell import Cell

STEPOVER_M = 0.002
PASSES = 3


@pytest.fixture(scope="module")
def ground():
    """(raster cell, episode, the PI's raster run) on the curved part."""
    cell = Cell.build("curved", **{"removal.enabled": True}, **QUIET)
    cells = raster.raster_cell(cell, "curved", PASSES, STEPOVER_M)
    params = streams.episode_set(cells, 1, "evaluation", 0, cells.part_names[0])[0]
    pi = classical.controller_table(cells.cfg, PIGains(), None, np)["pi"]
    out = raster.run_raster(cells, params, lambda p: baselines.stateful(pi, p))
    return cells, params, out


def test_the_passes_share_one_grid_and_lie_a_stepover_apart(ground):
    cells, _, _ = ground
    assert cells.part_names == ("curved@0", "curved@1", "curved@2")
    origins = cells.consts.removal_origin_xy_m
    assert np.all(origins == origins[0])
    shift = cells.parts[2].waypoints_xy_m - cells.parts[0].waypoints_xy_m
    np.testing.assert_allclose(shift, [[0.0, 2 * STEPOVER_M]] * 3, atol=1e-12)  # along +y
    # each pass is reached from its own start posture
    assert not np.allclose(cells.consts.q_start[0], cells.consts.q_start[2])


def test_the_grid_carries_from_pass_to_pass(ground):
    """The last pass's grid holds every pass's volume, and each groove lies where its pass
    ran: the cross-section mid-pass is symmetric about the middle pass."""
    cells, params, out = ground
    passes = out["pass_volume_m3"]
    assert len(passes) == PASSES and np.all(passes > 0)
    assert float(out["removed_volume_m3"]) == pytest.approx(float(np.sum(passes)), rel=1e-9)
    assert float(out["removed_volume_m3"]) == pytest.approx(
        float(np.sum(out["removal_depth_m"])) * cells.cfg.removal.cell_size_m ** 2, rel=1e-9)
    metrics, (offsets, depth) = raster_eval.area_metrics(cells, params, out)
    assert offsets[-1] == pytest.approx((PASSES - 1) * STEPOVER_M, abs=cells.cfg.removal.cell_size_m)
    np.testing.assert_allclose(depth, depth[::-1], rtol=0.05)
    assert depth[len(depth) // 2] > 1.05 * max(depth[0], depth[-1])  # the edges: one flank
    # overlapping grooves: the area's mean depth is of the order of one groove's cross-section
    # over the stepover; the edges hold outer flanks, so it is less than that
    assert 0.6 * metrics["expected_depth_um"] < metrics["depth_mean_um"] < 1.2 * metrics[
        "expected_depth_um"]
    assert 0.0 < metrics["depth_cv"] < 0.5 and metrics["terminated_passes"] == 0


def test_a_second_pass_on_the_same_line_presses_less():
    """Stepover far below the patch: the second pass runs in the first one's groove, the
    contact sees the groove, and it removes less than the first did."""
    cell = Cell.build("planar", **{"removal.enabled": True,
                                   "removal.preston_coefficient_per_pa": 1e-9}, **QUIET)
    cells = raster.raster_cell(cell, "planar", 2, 1e-5)
    params = streams.episode_set(cells, 1, "evaluation", 0, cells.part_names[0])[0]
    out = raster.run_raster(cells, params, lambda p: np.zeros(cells.cfg.episode_steps))
    first, second = out["pass_volume_m3"]
    assert second < 0.97 * first, (first, second)


@pytest.mark.parametrize("passes, stepover_m, message", [
    (0, 0.002, "--passes must be an integer"),
    (2.5, 0.002, "--passes must be an integer"),
    (3, -0.001, "--stepover must be finite and > 0"),
    (30, 0.004, "leaves the part"),
])
def test_a_bad_raster_is_refused(passes, stepover_m, message):
    cell = Cell.build("curved", **{"removal.enabled": True})
    with pytest.raises(ValueError, match=message):
        raster.raster_cell(cell, "curved", passes, stepover_m)


def test_a_raster_needs_removal():
    with pytest.raises(ValueError, match="needs removal on"):
        raster.raster_cell(Cell.build("planar"), "planar", 2, 0.002)
