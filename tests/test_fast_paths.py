"""The twin's numpy fast paths (`grind_mjx.task.arrays` and the `xp is np` branches of the
control code) give the general code's numbers bit for bit: helper by helper, and over whole
episodes of the twin."""

import numpy as np
import pytest

from grind_mjx.control import classical, sensing
from grind_mjx.control.geometry import cross, path_point
from grind_mjx.control.streams import episode_set
from grind_mjx.evaluation import baselines
from grind_mjx.task import arrays, surfaces
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin


GENERAL = arrays.GeneralNumpy()
SHAPES = [(3,), (4, 3), (2, 5, 3)]


@pytest.mark.parametrize("shape", SHAPES)
def test_array_helpers_match_the_general_functions(shape):
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal(shape) * 2, rng.standard_normal(shape[-1:])
    a.flat[0] = np.nan  # NaN goes through clip as NaN, and fails `all` of isfinite
    parts = [a[..., 0], a[..., 1] * b[0], np.zeros_like(a[..., 2])]
    for fast, general in [
            (arrays.stack_last(parts, np), arrays.stack_last(parts, GENERAL)),
            (arrays.clip(a, -1.0, 1.0, np), arrays.clip(a, -1.0, 1.0, GENERAL)),
            (arrays.all_last(np.isfinite(a), np), arrays.all_last(np.isfinite(a), GENERAL)),
            (cross(a, b, np), cross(a, b, GENERAL)),
            (surfaces.plate_quaternion(a, np), surfaces.plate_quaternion(a, GENERAL))]:
        assert fast.shape == general.shape and fast.dtype == general.dtype
        np.testing.assert_array_equal(fast, general)
    assert np.isnan(arrays.clip(a, -1.0, 1.0, np).flat[0])
    np.testing.assert_array_equal(arrays.eye(shape[-1], np), np.eye(shape[-1]))
    with pytest.raises(ValueError):  # the shared identity cannot be written to
        arrays.eye(3, np)[0, 0] = 2.0


@pytest.mark.parametrize("item_ndim, history_length", [(0, 4), (1, 4), (1, 1), (1, 0)])
def test_push_newest_matches_the_general_path(item_ndim, history_length):
    rng = np.random.default_rng(2)
    item = (6,) * item_ndim
    for batch in [(), (3,)]:
        history = rng.standard_normal(batch + (history_length,) + item)
        value = rng.standard_normal(batch + item)
        fast = sensing.push_newest(history, value, item_ndim, np)
        general = sensing.push_newest(history, value, item_ndim, GENERAL)
        assert fast.shape == history.shape
        np.testing.assert_array_equal(fast, general)


def test_path_point_on_one_chord_matches_the_one_hot_sum():
    rng = np.random.default_rng(3)
    waypoints = np.cumsum(rng.uniform(0.0, 0.02, (6, 3)), axis=0)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    # before the start, on every chord, on the waypoints themselves, and past the end
    arcs = np.concatenate([[-0.01, cum[-1] + 0.01], cum, rng.uniform(0.0, cum[-1], 30)])
    for arc in arcs:
        np.testing.assert_array_equal(path_point(waypoints, cum, arc, np),
                                      path_point(waypoints, cum, arc, GENERAL))


@pytest.mark.parametrize("part, overrides", [
    ("curved", {}),
    ("procedural", {"removal.enabled": True, "sensor_delay_range_steps": (0, 2),
                    "sensor_drift_range_n_per_s": 0.05, "path_preview_steps": 2}),
])
def test_twin_traces_are_bit_identical_to_the_general_code(part, overrides):
    cell = Cell.build(part, **overrides)
    params = episode_set(cell, 1, "evaluation", 0)[0]
    pi = lambda o, m: classical.pi_act(o, m, cell.cfg, classical.PIGains(), np)  # noqa: E731
    fast, general = Twin(cell, seed=5), Twin(cell, seed=5)
    general.xp = GENERAL
    traces = [t.rollout(params, baselines.stateful(pi, params)) for t in (fast, general)]
    assert len(traces[0]["reward"]) == cell.cfg.episode_steps
    assert traces[0].keys() == traces[1].keys()
    for key in traces[0]:
        np.testing.assert_array_equal(traces[0][key], traces[1][key], err_msg=key)
    assert np.ptp(traces[0]["normal_force_n"]) > 1.0  # the traces press and vary
