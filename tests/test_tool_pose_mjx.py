"""The tool that follows the part in MJX against the twin: the forces, the tool's angle to the
normal, the raw reading, the fixture's and the estimate's errors, and removal with them."""

import jax
import numpy as np
import pytest

from conftest import stack_params
from grind_mjx import control
from grind_mjx.control import EpisodeParams, tool_pose
from grind_mjx.twin.twin import Twin

STEPS = 200


def _gentle(seed):
    """A dz sequence that moves the head by about +-1 mm."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS)
    return np.clip(0.3 * np.sin(2 * np.pi * t / 50 + seed) + 0.05 * rng.normal(size=STEPS), -1, 1)


@pytest.fixture(scope="module")
def compared(follow_rollout):
    """(cell, episodes, dz (E, T), the MJX traces, the twin traces): the ridge at 1,500 and
    20,000 N/m (re-taught for it), under no dz and gentle dz, and the curved part, each with
    its own tool estimate error and fixture error."""
    cell, rollout = follow_rollout
    ridge, curved = cell.part_index("ridge"), cell.part_index("curved")
    tilts = [(0.0, 0.0), (0.7, 0.4), (2.0, 0.5), (4.0, 0.3), (5.5, 0.2)]
    episodes, dz = [], []
    for i, (k, gentle) in enumerate([(1500.0, False), (1500.0, True), (20000.0, False),
                                     (20000.0, True), (2500.0, True)]):
        angle, tilt = tilts[i]
        p = EpisodeParams(0.003 if i == 4 else 0.001 * (i % 2), k, 0.3, 10.0, np.zeros(6),
                          part=curved if i == 4 else ridge,
                          tool_mass_error_kg=0.01 * (i - 2),
                          tool_com_error_m=np.array([0.002, -0.001, 0.001]) * (i % 3),
                          fixture_rot=tool_pose.rotation_about_horizontal(
                              np.asarray(angle), np.asarray(np.radians(tilt)), np),
                          fixture_shift_m=np.array([0.0, 0.0003, -0.0004]) * i * 1500.0 / k)
        episodes.append(control.reteach_for_stiffness(control.as_params(p, np, np.float64),
                                                      cell.consts, cell.cfg, np))
        # gentle: the press swings by about the same force at every stiffness
        dz.append(_gentle(i) * min(1.0, 2000.0 / k) if gentle else np.zeros(STEPS))
    dz = np.asarray(dz, np.float32)
    mjx = rollout(stack_params(episodes), dz, jax.random.split(jax.random.PRNGKey(0), len(dz)))
    mjx = {k: np.asarray(v) for k, v in mjx.items()}
    twins = [Twin(cell).rollout(p, dz[i].astype(np.float64)) for i, p in enumerate(episodes)]
    return cell, episodes, dz, mjx, twins


def test_mjx_matches_the_twin_on_the_ridge_with_the_tool_along_the_normal(compared):
    cell, episodes, _, mjx, twins = compared
    target = cell.cfg.target_force_n
    for i, twin in enumerate(twins):
        assert len(twin["normal_force_n"]) == STEPS and not mjx["done"][i].any(), i
        assert np.mean(twin["normal_force_n"] > 1.0) > 0.9, i  # compared in contact
        rms = np.sqrt(np.mean((mjx["normal_force_n"][i] - twin["normal_force_n"]) ** 2))
        assert rms <= 0.02 * target, (i, float(episodes[i].stiffness_n_per_m), rms)
        # the tool's angle to the normal under the head, and the reading before compensation
        np.testing.assert_allclose(mjx["tool_normal_angle_deg"][i],
                                   twin["tool_normal_angle_deg"], atol=0.05)
        raw_rms = np.sqrt(np.mean((mjx["wrench_raw"][i, :, :3] - twin["wrench_raw"][:, :3]) ** 2))
        assert raw_rms <= 0.02 * target, (i, raw_rms)
        # the compensation used the episode's own estimate in both engines
        np.testing.assert_allclose(mjx["wrench_raw"][i] - mjx["wrench"][i],
                                   twin["wrench_raw"] - twin["wrench"], atol=2e-3)


def test_the_tool_stays_on_the_normal_of_the_part_as_it_sits(compared):
    """With the part off its taught pose the tool follows the taught normal: the angle to the
    part's real normal is the fixture's tilt, give or take its projection, and no more."""
    cell, episodes, _, _, twins = compared
    for p, twin in zip(episodes, twins):
        tilt = np.degrees(np.arccos(np.clip(p.fixture_rot[2, 2], -1, 1)))
        assert twin["tool_normal_angle_deg"].max() <= tilt + 1.0, (tilt, twin[
            "tool_normal_angle_deg"].max())


def test_removal_composes_with_the_tool_along_the_normal(compared):
    """Conservation within 1 % in both engines (Preston's law against the volume removed and
    the grid's), MJX's grid within 2 % RMS of the twin's mean depth."""
    cell, _, _, mjx, twins = compared
    preston = cell.cfg.removal.preston_coefficient_per_pa * cell.cfg.control_period_s
    for i, twin in enumerate(twins):
        engines = (twin, {k: v[i] for k, v in mjx.items()})
        for engine in engines:
            expected = preston * np.sum(np.maximum(engine["normal_force_n"], 0)
                                        * engine["cutting_speed_m_per_s"])
            assert expected > 1e-11  # it cut
            np.testing.assert_allclose(engine["removed_volume_m3"], expected, rtol=0.01)
            grid = engine["removal_depth_m"].sum() * engine["removal_cell_m"] ** 2
            np.testing.assert_allclose(grid, expected, rtol=0.01)
        depth = twin["removal_depth_m"]
        ground = depth > 0.05 * depth.max()
        rms = np.sqrt(np.mean((mjx["removal_depth_m"][i] - depth)[ground] ** 2))
        assert rms <= 0.02 * depth[ground].mean(), (i, rms / depth[ground].mean())
