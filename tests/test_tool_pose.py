"""The tool that follows the part: its axis along the normal, the gravity compensation that
turns with it, the compensation's tool estimate and the part's fixture error (the twin)."""

import numpy as np
import pytest

from conftest import QUIET
from grind_mjx import control
from grind_mjx.control import EpisodeParams, tool_pose
from grind_mjx.control.sensing import GRAVITY_M_PER_S2
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin


def _pass(k=2000.0, offset=0.0, **fields):
    return EpisodeParams(offset, k, 0.3, 10.0, np.zeros(6), **fields)


@pytest.fixture(scope="module")
def cells():
    """Noise-free cells: (arm, tool axis, part) -> Cell."""
    out = {}
    for arm in ("panda", "ur5e"):
        for part in ("curved", "ridge"):
            out[arm, "normal", part] = Cell.build(part, tool_axis="normal",
                                                  **{"robot.builtin": arm}, **QUIET)
    out["panda", "vertical", "ridge"] = Cell.build("ridge", **QUIET)
    return out


@pytest.mark.parametrize("arm", ["panda", "ur5e"])
@pytest.mark.parametrize("part", ["curved", "ridge"])
def test_the_tool_follows_the_parts_normal_within_a_degree(cells, arm, part):
    """Along the whole pass, in contact: the tool's z within 1 degree of the inward normal
    under the head, while the normal turns by tens of degrees."""
    trace = Twin(cells[arm, "normal", part]).rollout(_pass(), np.zeros(200))
    assert len(trace["normal_force_n"]) == 200 and trace["in_contact"].all()
    assert trace["tool_normal_angle_deg"].max() <= 1.0, trace["tool_normal_angle_deg"].max()
    rot = trace["wrench_raw"]  # the weight turns in the sensor: its x or y swings
    assert np.ptp(rot[:, :2], axis=0).max() > (1.0 if part == "ridge" else 0.5)


def test_a_vertical_tool_on_the_ridge_stands_far_off_its_normal(cells):
    trace = Twin(cells["panda", "vertical", "ridge"]).rollout(_pass(), np.zeros(200))
    assert trace["tool_normal_angle_deg"].max() > 30.0


def test_the_ridges_normal_sweeps_forty_degrees_each_way(cells):
    cell = cells["panda", "normal", "ridge"]
    path = control.episode_path(cell.consts, control.nominal_params(), np)
    arcs = control.path_arc_m(path.start_arc_m, np.arange(201), cell.cfg, np)
    axes = np.array([control.tool_rotation_at(cell.consts, control.nominal_params(), path, a,
                                              cell.cfg, np)[:, 2] for a in arcs])
    sweep = np.degrees(np.arctan2(axes[:, 1], -axes[:, 2]))
    assert sweep.min() < -40.0 and sweep.max() > 40.0


def test_the_tools_yaw_holds_and_its_axis_turns_smoothly(cells):
    """The commanded orientation every 0.1 mm of arc: no step at a waypoint, and the tool's x
    stays in the plane of its yaw and z."""
    cell = cells["ur5e", "normal", "curved"]
    path = control.episode_path(cell.consts, control.nominal_params(), np)
    arcs = np.arange(0.0, float(path.cum_arc_m[-1]), 1e-4)
    rots = np.array([control.tool_rotation_at(cell.consts, control.nominal_params(), path, a,
                                              cell.cfg, np) for a in arcs])
    step = np.degrees(np.arccos(np.clip(np.sum(rots[1:, :, 2] * rots[:-1, :, 2], axis=1), -1, 1)))
    assert step.max() < 0.1  # 0.1 mm of arc on a 150 mm radius turns 0.04 degrees
    yaw_x = cell.consts.rot_des[:, 0]
    np.testing.assert_allclose(np.einsum("nji,j->ni", rots, yaw_x) @ [0, 1, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("nij,nik->njk", rots, rots), np.broadcast_to(
        np.eye(3), rots.shape), atol=1e-12)


def test_lead_and_tilt_lean_the_tool_by_their_angles(cells):
    base = cells["panda", "normal", "curved"]
    cell = Cell.build("curved", tool_axis="normal", tool_lead_deg=10.0, tool_tilt_deg=-5.0,
                      **QUIET)
    path = control.episode_path(cell.consts, control.nominal_params(), np)
    arc = float(path.start_arc_m) + 0.02
    lean = control.tool_rotation_at(cell.consts, control.nominal_params(), path, arc, cell.cfg, np)
    square = control.tool_rotation_at(base.consts, control.nominal_params(), path, arc, base.cfg,
                                      np)
    feed = path.waypoints_m[-1] - path.waypoints_m[0]
    feed = feed - (feed @ square[:, 2]) * square[:, 2]
    feed /= np.linalg.norm(feed)
    left = np.cross(feed, square[:, 2])
    z = lean[:, 2]
    assert np.degrees(np.arctan2(z @ feed, z @ square[:, 2])) == pytest.approx(10.0, abs=0.05)
    assert np.degrees(np.arctan2(z @ left, z @ square[:, 2])) == pytest.approx(-5.0, abs=0.05)
    trace = Twin(cell).rollout(_pass(), np.zeros(100))
    lean_deg = np.degrees(np.arccos(np.cos(np.radians(10.0)) * np.cos(np.radians(5.0))))
    assert np.median(trace["tool_normal_angle_deg"]) == pytest.approx(lean_deg, abs=1.0)


def test_dz_acts_along_the_tool(cells):
    """A press of 2 mm moves the TCP 2 mm along the tool's axis, not along world z."""
    cell = cells["panda", "normal", "ridge"]
    quiet = Twin(cell).rollout(_pass(), np.zeros(15))
    pressed = Twin(cell).rollout(_pass(offset=0.002), np.zeros(15))
    move = pressed["tcp_pos_m"][-1] - quiet["tcp_pos_m"][-1]
    path = control.episode_path(cell.consts, control.nominal_params(), np)
    arc = control.path_arc_m(path.start_arc_m, 15, cell.cfg, np)
    axis = control.tool_rotation_at(cell.consts, control.nominal_params(), path, arc,
                                    cell.cfg, np)[:, 2]
    assert abs(axis[2]) < 0.95  # the tool leans here
    cosine = move @ axis / np.linalg.norm(move)
    assert cosine > 0.99, cosine


SETTLED = 10
"""Control periods after the start in free air before the arm has settled from its start
posture's linearisation (30 mm off the press it is solved for)."""


@pytest.fixture(scope="module")
def free_air():
    """Cells whose pass runs 30 mm off the ridge: the tool in free air while it turns by 10
    degrees each way, at 5 mm/s (at 20 mm/s the arm's servos ring as it turns, which the
    compensation of the weight alone leaves in the reading: docs/design.md)."""
    lifted = dict(initial_offset_centre_m=-0.03, initial_offset_range_m=0.0,
                  feed_speed_m_per_s=0.005, **QUIET)
    return (Cell.build("ridge", tool_axis="normal", **lifted),
            Cell.build("ridge", tool_axis="normal", tool_mass_error_range_kg=(0.03, 0.03),
                       **lifted))


def test_gravity_compensation_turns_with_the_sensor(free_air):
    exact, _ = free_air
    trace = Twin(exact).rollout(_pass(offset=-0.03), np.zeros(200))
    assert not trace["in_contact"].any()
    assert np.linalg.norm(trace["wrench"][SETTLED:, :3], axis=1).max() <= 0.02
    assert np.ptp(trace["wrench_raw"][SETTLED:, :2], axis=0).max() > 0.5
    # the raw reading is the tool's weight in the sensor frame, compensation undone
    weight = np.linalg.norm(trace["wrench_raw"][SETTLED:, :3], axis=1)
    np.testing.assert_allclose(weight, exact.consts.tool_mass_kg * GRAVITY_M_PER_S2, rtol=0.01)


def test_a_mass_estimate_error_leaves_its_weight_in_the_reading(free_air):
    exact, heavy = free_air
    twin = Twin(heavy)
    params = twin.sample_params()
    assert float(params.tool_mass_error_kg) == pytest.approx(0.03)
    trace = twin.rollout(params._replace(offset_m=-0.03), np.zeros(200))
    left = np.linalg.norm(trace["wrench"][SETTLED:, :3], axis=1)
    np.testing.assert_allclose(left, 0.03 * GRAVITY_M_PER_S2, rtol=0.05)
    # a bias that turns in the sensor frame along the pass
    assert np.ptp(trace["wrench"][SETTLED:, :2], axis=0).max() > 0.03


def test_the_tool_estimate_and_the_fixture_are_drawn_within_their_ranges_and_only_when_asked():
    cfg = with_overrides(CellConfig(), {"tool_mass_error_range_kg": (-0.02, 0.05),
                                        "tool_com_error_m": 0.004,
                                        "fixture_tilt_range_deg": 1.0,
                                        "fixture_shift_range_m": 0.002}).validate()
    cell = Cell.build("planar", cfg=cfg)
    twin = Twin(cell, seed=3)
    draws = [twin.sample_params() for _ in range(200)]
    mass = np.array([float(p.tool_mass_error_kg) for p in draws])
    com = np.array([np.linalg.norm(p.tool_com_error_m) for p in draws])
    tilt = np.array([np.degrees(np.arccos(np.clip(p.fixture_rot[2, 2], -1, 1))) for p in draws])
    shift = np.array([np.linalg.norm(p.fixture_shift_m) for p in draws])
    assert -0.02 <= mass.min() < -0.01 and 0.04 < mass.max() <= 0.05
    assert com.max() <= 0.004 and com.max() > 0.003
    assert tilt.max() <= 1.0 + 1e-9 and tilt.max() > 0.9 and np.std(tilt) > 0.2
    assert shift.max() <= 0.002 and shift.max() > 0.0017
    for p in draws[:5]:
        np.testing.assert_allclose(p.fixture_rot @ p.fixture_rot.T, np.eye(3), atol=1e-12)
        assert abs(p.fixture_rot[2] @ [0, 0, 1] - np.cos(np.radians(
            np.degrees(np.arccos(p.fixture_rot[2, 2]))))) < 1e-12
    plain = Twin(Cell.build("planar"), seed=3).sample_params()
    assert plain.tool_mass_error_kg is None and plain.fixture_rot is None


def test_a_fixture_shift_moves_the_part_under_the_head():
    """The part 1 mm higher on planar: the taught path presses 1 mm deeper, about 2 N more at
    2,000 N/m; a 1 degree tilt turns the normal under the head by 1 degree."""
    cell = Cell.build("planar", fixture_shift_range_m=0.001, fixture_tilt_range_deg=1.0, **QUIET)
    level = Twin(cell).rollout(_pass(), np.zeros(50))
    up = _pass(fixture_rot=np.eye(3), fixture_shift_m=np.array([0.0, 0.0, 0.001]))
    raised = Twin(cell).rollout(up, np.zeros(50))
    extra = raised["normal_force_n"][-10:].mean() - level["normal_force_n"][-10:].mean()
    assert extra == pytest.approx(2.0, rel=0.15)
    tilt = tool_pose.rotation_about_horizontal(np.asarray(0.3), np.asarray(np.radians(1.0)), np)
    twin = Twin(cell)
    twin.rollout(_pass(fixture_rot=tilt, fixture_shift_m=np.zeros(3)), np.zeros(20))
    angle = np.degrees(np.arccos(twin.state.plate_normal[2]))
    assert angle == pytest.approx(1.0, abs=0.01)
    trace = twin.rollout(_pass(fixture_rot=tilt, fixture_shift_m=np.zeros(3)), np.zeros(100))
    assert np.ptp(trace["normal_force_n"][20:]) > 0.3  # the tilted part drifts the force


@pytest.mark.parametrize("field,value,words", [
    ("tool_axis", "sideways", "['vertical', 'normal']"),
    ("tool_lead_deg", 45.0, "[-30, 30]"),
    ("tool_tilt_deg", 5.0, "needs tool_axis 'normal'"),
    ("tool_mass_error_range_kg", (0.05, 0.01), "LOW <= HIGH"),
    ("tool_com_error_m", -0.001, ">= 0"),
    ("fixture_tilt_range_deg", 20.0, "[0, 10]"),
    ("fixture_shift_range_m", 0.05, "[0, 0.01]"),
])
def test_bad_tool_and_fixture_fields_name_the_field(field, value, words):
    with pytest.raises(ValueError, match=field) as err:
        with_overrides(CellConfig(), {field: value}).validate()
    assert words in str(err.value)


def test_a_pose_out_of_reach_names_the_pose_the_angle_and_the_arm():
    with pytest.raises(ValueError) as err:
        Cell.build("ridge", tool_axis="normal", **{"robot.base_pos_m": (-0.35, 0.0, 0.0)})
    message = str(err.value)
    assert "'ridge'" in message and "degrees off vertical" in message and "'panda'" in message


def test_the_twins_float_path_follows_the_normal_as_the_shared_code_does(cells):
    """The single twin's `ScalarSurface` solves the tool's orientation as the batched code
    does: the same force trace to 1e-9 N with the tool along the ridge's normal."""
    cell = cells["ur5e", "normal", "ridge"]
    fast = Twin(cell).rollout(_pass(offset=0.001), np.zeros(100))
    shared = Twin(cell, scalar_surface=False).rollout(_pass(offset=0.001), np.zeros(100))
    np.testing.assert_allclose(fast["normal_force_n"], shared["normal_force_n"], atol=1e-9)
    np.testing.assert_allclose(fast["tool_normal_angle_deg"], shared["tool_normal_angle_deg"],
                               atol=1e-9)
