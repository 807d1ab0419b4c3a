"""Episodes as MCAP logs: the file opens with the `mcap` reader with Foxglove's schema names,
and turns back into the trace's own arrays, bit for bit; a safety stop is logged with its
reason; a file that is not a log is refused naming it."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from grind_mjx import control
from grind_mjx.evaluation import mcap_log
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """One planar episode with removal on and one pressed into the safety limit, logged."""
    cell = Cell.build("planar", **{"removal.enabled": True})
    params = control.nominal_params(0)._replace(stiffness_n_per_m=2000.0, friction=0.3,
                                                target_force_n=10.0)
    steps = cell.cfg.episode_steps
    dz = 0.3 * np.sin(np.arange(steps) / 7.0)
    traces = {"planar/wavy": Twin(cell).rollout(params, dz),
              "planar/pressed": Twin(cell).rollout(params, np.ones(steps))}
    path = str(tmp_path_factory.mktemp("log") / "episodes.mcap")
    mcap_log.write_episodes(path, {k: (t, 10.0) for k, t in traces.items()},
                            cell.cfg.control_period_s, steps)
    return path, traces, cell


def test_the_log_has_its_topics_under_foxglove_schema_names(logged):
    path, traces, _ = logged
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    for name in ("wavy", "pressed"):
        assert topics[f"/planar/{name}/tcp_pose"] == "foxglove.PoseInFrame"
        assert topics[f"/planar/{name}/depth"] == "foxglove.Grid"
        assert topics[f"/planar/{name}/wrench_raw"] == "grind_mjx.WrenchInFrame"
        assert topics[f"/planar/{name}/control"] == "grind_mjx.ControlStep"
    assert topics["/planar/pressed/stop"] == "foxglove.Log"
    assert "/planar/wavy/stop" not in topics  # it ran to its end
    schema = json.loads(next(s for s in summary.schemas.values()
                             if s.name == "foxglove.PoseInFrame").data)
    assert set(schema["properties"]["pose"]["properties"]) == {"position", "orientation"}


def test_a_log_reads_back_as_the_traces_arrays(logged):
    path, traces, cell = logged
    log = mcap_log.read_log(path)
    for name, trace in traces.items():
        steps = len(trace["normal_force_n"])
        got = {topic: log[f"/{name}/{topic}"] for topic in ("wrench_raw", "wrench", "tcp_pose",
                                                            "control", "depth")}
        np.testing.assert_array_equal(got["wrench_raw"]["force"], trace["wrench_raw"][:, :3])
        np.testing.assert_array_equal(got["wrench"]["torque"], trace["wrench"][:, 3:])
        np.testing.assert_array_equal(got["tcp_pose"]["position"], trace["tcp_pos_m"])
        np.testing.assert_array_equal(got["control"]["normal_force_n"], trace["normal_force_n"])
        np.testing.assert_array_equal(got["control"]["action"], trace["action"])
        np.testing.assert_array_equal(got["control"]["force_error_n"], trace["force_error_n"])
        assert np.all(got["control"]["target_force_n"] == 10.0)
        np.testing.assert_array_equal(got["depth"]["depth_um"], trace["removal_depth_m"] * 1e6)
        rot = [mcap_log.rotation_from_xyzw(q) for q in got["tcp_pose"]["orientation"]]
        np.testing.assert_allclose(rot, trace["tcp_rot"], atol=1e-12)
        np.testing.assert_allclose(got["control"]["time_s"],
                                   np.arange(1, steps + 1) * cell.cfg.control_period_s)


def test_a_safety_stop_is_logged_with_its_reason(logged):
    path, traces, cell = logged
    steps = len(traces["planar/pressed"]["normal_force_n"])
    assert steps < cell.cfg.episode_steps  # pressed into the limit
    (message,) = mcap_log.read_log(path)["/planar/pressed/stop"]["message"]
    assert f"after {steps} of {cell.cfg.episode_steps}" in message and "safety" in message


@pytest.mark.parametrize("turn", [0.0, 0.5, np.pi - 1e-4, np.pi])
def test_a_quaternion_gives_back_its_rotation(turn):
    axis = np.array([0.6, -0.8, 0.0])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(turn) * k + (1 - np.cos(turn)) * k @ k  # Rodrigues
    q = mcap_log.quaternion_xyzw(rot)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12) and q[3] >= 0
    np.testing.assert_allclose(mcap_log.rotation_from_xyzw(q), rot, atol=1e-12)


def test_a_file_that_is_not_a_log_is_refused_naming_it(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("not an mcap file")
    with pytest.raises(ValueError, match="notes.mcap: not a readable MCAP log"):
        mcap_log.read_log(str(bad))
