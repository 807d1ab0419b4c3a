"""The public API from outside: a user's PNG height-map part through make_twin / make_env and
rollout_dz. (MJX against the twin on a user's map: tests/test_surfaces.py, on the suite's one
compiled program.)"""

import numpy as np

import grind_mjx
from conftest import reference_path
from grind_mjx import HeightmapConfig


def test_users_heightmap_in_both_engines(tmp_path):
    x = np.linspace(-1.0, 1.0, 64)
    y = np.linspace(-1.0, 1.0, 48)[:, None]
    heights = np.cos(1.1 * x)[None, :] + 0.2 * np.sin(2.0 * y + 0.5 * x)  # a twisted crown
    png = tmp_path / "part.png"
    import matplotlib.image

    matplotlib.image.imsave(png, (heights - heights.min()) / np.ptp(heights), cmap="gray")
    part = HeightmapConfig(path=str(png), extent_x_m=0.15, extent_y_m=0.11, height_range_m=0.008,
                           waypoints_xy_m=((-0.05, -0.01), (0.0, 0.015), (0.05, 0.0)))
    quiet = dict(heightmap=part, sensor_noise_std_n=0.0, sensor_bias_range_n=0.0)
    twin = grind_mjx.make_twin("heightmap", **quiet)
    env = grind_mjx.make_env("heightmap", **quiet)
    params = grind_mjx.EpisodeParams(0.002, 2600.0, 0.35, 10.0, np.zeros(6))
    dz = 0.3 * np.sin(np.linspace(0, 6, 200))
    a = grind_mjx.rollout_dz(twin, dz, params)
    assert len(a["normal_force_n"]) == 200 and a["wrench"].shape == (200, 6)
    assert a["normal_force_n"].min() > 1.0  # in contact throughout
    # the MJX env holds the same part: the same grid and the same taught path
    np.testing.assert_array_equal(env.cell.parts[0].grid_m, twin.cell.parts[0].grid_m)
    np.testing.assert_allclose(reference_path(env.cell).waypoints_m,
                               reference_path(twin.cell).waypoints_m)
