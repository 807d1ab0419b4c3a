"""Physical calibration in the C engine: stiffness in N/m, gravity compensation, open-loop swing."""

import mujoco
import numpy as np
import pytest

from conftest import CALIBRATION_TOLERANCE, reference_path
from grind_mjx import control
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin
from grind_mjx.task.workpieces import SURFACE_Z_M

PRESS_FORCE_N = 5.0


def press_ratio(twin: Twin, stiffness: float) -> float:
    """Steady-state normal force / indentation of the head into the undeformed planar top."""
    press = PRESS_FORCE_N / stiffness  # commanded depth; the arm's own compliance takes some
    offset = press - twin.cell.consts.nominal_press_m
    trace = twin.rollout(EpisodeParams(offset, stiffness, 0.3, 10.0, np.zeros(6)), np.zeros(150))
    indentation = SURFACE_Z_M - trace["tcp_pos_m"][50:, 2]
    return float(np.mean(trace["normal_force_n"][50:]) / np.mean(indentation))


@pytest.mark.parametrize("arm", ["panda", "ur5e"])
@pytest.mark.parametrize("stiffness", [300.0, 3000.0, 30000.0])
def test_stiffness_is_n_per_m(arm_cells, arm, stiffness):
    ratio = press_ratio(Twin(arm_cells[arm]["planar"]), stiffness)
    assert abs(ratio / stiffness - 1.0) <= CALIBRATION_TOLERANCE, ratio


@pytest.mark.parametrize("arm", ["panda", "ur5e"])
def test_gravity_compensation_at_random_poses(arm_cells, arm):
    cell = arm_cells[arm]["planar"]
    m, ids, c = cell.model, cell.ids, cell.consts
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    ranges = m.jnt_range[[m.joint(name).id for name in cell.arm.joints]]
    checked = 0
    while checked < 25:
        q = c.q_start[0] + rng.uniform(-0.8, 0.8, len(ids.arm_qpos))
        q = np.clip(q, ranges[:, 0] + 0.05, ranges[:, 1] - 0.05)
        mujoco.mj_resetData(m, d)
        d.qpos[ids.arm_qpos] = q
        d.ctrl[ids.arm_act] = q
        d.qpos[ids.workpiece_qpos] = -0.3  # far below the head: no contact
        mujoco.mj_forward(m, d)
        if d.ncon:
            continue
        raw_force, raw_torque = ids.force_torque(d.sensordata)
        f, t = control.compensate_gravity(raw_force, raw_torque, d.site_xmat[ids.ft_site].reshape(3, 3),
                                          c.tool_mass_kg, c.tool_com_site_m, np)
        raw = np.linalg.norm(raw_force)
        assert raw == pytest.approx(0.3 * control.GRAVITY_M_PER_S2, rel=1e-3)  # sensor weighs 0.3 kg
        assert np.linalg.norm(f) < 0.05 and np.linalg.norm(t) < 0.005, (q, f, t)
        checked += 1


def test_curved_chords_swing_the_open_loop_force(quiet_cells):
    """Without force control, the taught chords swing the force by at least +-50 % of target."""
    twin = Twin(quiet_cells["curved"])
    cfg = twin.cfg
    trace = twin.rollout(EpisodeParams(0.0, cfg.stiffness_nominal_n_per_m, 0.3,
                                       cfg.target_force_n, np.zeros(6)), np.zeros(200))
    f = trace["normal_force_n"][10:]
    assert len(trace["normal_force_n"]) == 200
    assert np.max(np.abs(f - cfg.target_force_n)) >= 0.5 * cfg.target_force_n
    assert (f.max() - f.min()) >= 0.5 * cfg.target_force_n


def test_mount_starts_touching(quiet_cells):
    """Reset places the mount so the head just touches: no impact in the first period."""
    twin = Twin(quiet_cells["planar"])
    for offset in (-0.004, 0.0, 0.01):
        trace = twin.rollout(EpisodeParams(offset, 2000.0, 0.3, 10.0, np.zeros(6)), np.zeros(5))
        expected = 2000.0 * max(twin.cell.consts.nominal_press_m + offset, 0.0)
        assert abs(trace["normal_force_n"][0] - expected) < 0.25 * expected + 0.5


def test_curved_start_is_at_rest_on_the_chord(quiet_cells):
    """The taught chord starts below the curved surface; the mount is pressed by that too, so
    the first period's force is the spring's preload, not an impact."""
    twin = Twin(quiet_cells["curved"])
    depth = reference_path(twin.cell).start_depth_m
    assert 0.002 < depth < 0.006  # the chord's sagitta at the start arc
    trace = twin.rollout(EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6)), np.zeros(3))
    expected = 2000.0 * (depth + twin.cell.consts.nominal_press_m)
    assert abs(trace["normal_force_n"][0] - expected) < 0.1 * expected


@pytest.mark.parametrize("arm", ["panda", "ur5e"])
@pytest.mark.parametrize("workpiece", ["planar", "curved"])
def test_every_sweep_episode_starts_controllable(arm_cells, arm, workpiece):
    """At 300 and 30,000 N/m each sweep episode starts touching the surface, pressed by
    F_target / k plus its scaled offset: far below the safety limit, with every controller.
    The first period's force lies between the part's own preload and what is left of it once
    the arm's servos (`arm_tcp_stiffness_n_per_m`, in series) have given way."""
    from grind_mjx.evaluation.twin_eval import sweep_episodes

    cell = arm_cells[arm][workpiece]
    twin, cfg = Twin(cell), cell.cfg
    depth = reference_path(cell).start_depth_m
    for k in (300.0, 30000.0):
        in_series = 1.0 / (1.0 / k + 1.0 / cell.consts.arm_tcp_stiffness_n_per_m)
        for p in sweep_episodes(cell, k, seed=0, count=4):
            scaled = max(float(p.offset_m) + depth + cell.consts.nominal_press_m, 0.0)
            assert k * scaled < 0.5 * cfg.safety_force_n  # F_target + k x (offset scaled)
            force = twin.rollout(p, np.zeros(3))["normal_force_n"][0]
            assert 0.75 * in_series * scaled - 0.5 < force < 1.1 * k * scaled + 0.5, (k, p)
