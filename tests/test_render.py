"""The picture's part: patches on the surface every engine uses, and the CLI's bad input.

Drawing itself needs OpenGL (the optional `render` extra), so it is not run here; what it
draws is computed without it.
"""

import subprocess
import sys

import numpy as np
import pytest

from grind_mjx.control import streams
from grind_mjx.task import surfaces
from grind_mjx.twin.cell import Cell
from grind_mjx.evaluation.render import surface_patches

from conftest import ROOT


@pytest.fixture(scope="module")
def procedural_cell():
    return Cell.build("procedural")


def test_patches_lie_on_the_surface_and_tilt_to_its_normal(procedural_cell):
    cell = procedural_cell
    params = streams.episode_set(cell, 1, "evaluation", 0)[0]
    centres, normals, heights, half = surface_patches(cell, params)
    part = cell.parts[0]
    rows, cols = part.grid_m.shape
    lo = part.origin_xy_m
    hi = lo + part.step_xy_m * (np.array([cols, rows]) - 1)
    # they tile the part's extent
    assert np.all(centres[:, :2] > lo) and np.all(centres[:, :2] < hi)
    np.testing.assert_allclose(len(centres) * 4 * half[0] * half[1], np.prod(hi - lo), rtol=1e-9)
    # on the surface with the episode's relief, which is not flat
    h, hx, hy = surfaces.height(cell.consts.bank, np.zeros(len(centres), int),
                                np.asarray(params.relief)[None], centres[:, 0], centres[:, 1], np)
    np.testing.assert_allclose(centres[:, 2], h, atol=1e-12)
    np.testing.assert_allclose(heights, h, atol=1e-12)
    assert np.ptp(heights) > 0.002
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(normals[:, 0] / normals[:, 2], -hx, atol=1e-9)


def test_each_seed_draws_its_own_procedural_part(procedural_cell):
    cell = procedural_cell
    a, b = (surface_patches(cell, streams.episode_set(cell, 1, "evaluation", s)[0])[2]
            for s in (0, 1))
    assert np.max(np.abs(a - b)) > 1e-3


@pytest.mark.parametrize("args, message", [
    (["--workpiece", "heightmap"], "needs --policy"),
    (["--seed", "-1"], "--seed"),
    (["--workpiece", "cube"], "invalid choice"),
    (["--policy", "/nonexistent/policy.npz"], "--policy"),
])
def test_bad_input_exits_2(args, message, tmp_path):
    out = subprocess.run([sys.executable, "-m", "grind_mjx.evaluation.render", "--out",
                          str(tmp_path / "x.png"), *args], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert not (tmp_path / "x.png").exists()
