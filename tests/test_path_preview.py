"""The path preview (`env.path_preview_steps`): the taught path's world-z motion over the last
and the next control periods, the same in the twin and in JAX, laid out as policy.json says."""

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import QUIET
from grind_mjx import control
from grind_mjx.twin.cell import Cell
from grind_mjx.task.config import CellConfig
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin
from grind_mjx.task.workpieces import CURVED_WAYPOINTS_XY_M

P = 2


@pytest.fixture(scope="module")
def curved_preview_twin():
    return Twin(Cell.build("curved", path_preview_steps=P, **QUIET))


def test_layout_ends_with_the_preview():
    history = 7 * CellConfig().history_length
    for mode, base in (("paper", 6), ("extended", 8), ("history", history)):
        cfg = CellConfig(observation_mode=mode, path_preview_steps=P)
        assert cfg.observation_size == len(cfg.observation_layout) == base + P + 1
        assert cfg.observation_layout[-(P + 1):] == (
            "path_dz[-1]/dz_max", "path_dz[0]/dz_max", "path_dz[1]/dz_max")
    assert CellConfig().observation_size == 7 * 8 + 3  # the default: 8 periods, preview 2
    assert CellConfig(path_preview_steps=0).observation_size == 7 * 8


@pytest.mark.parametrize("value", [-1, 17, 1.5, True])
def test_bad_preview_length(value):
    with pytest.raises(ValueError, match="path_preview_steps"):
        CellConfig(path_preview_steps=value).validate()


def test_preview_is_the_taught_chords_slope_and_steps_at_the_waypoint(curved_preview_twin):
    """On the curved part the path rises along its first chord and falls along its second, by
    the chord's slope x the feed per period; the preview sees the crest waypoint coming one
    period at a time, and entry j + 1 of one step is entry j of the next."""
    twin = curved_preview_twin
    cfg, cell = twin.cfg, twin.cell
    params = EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6))
    obs = twin.rollout(params, np.zeros(cfg.episode_steps))["obs"]
    preview = obs[:, -(P + 1):]
    path = control.episode_path(cell.consts, control.as_params(params, np, np.float64), np)
    wp = path.waypoints_m
    per_period = cfg.feed_speed_m_per_s * cfg.control_period_s
    slope = [(wp[i + 1, 2] - wp[i, 2]) / np.linalg.norm(wp[i + 1] - wp[i]) for i in (0, 1)]
    assert slope[0] > 0.1 and slope[1] < -0.1 and len(wp) == len(CURVED_WAYPOINTS_XY_M)
    rising = per_period * slope[0] / cfg.dz_max_m
    np.testing.assert_allclose(preview[1], rising, rtol=1e-9)
    np.testing.assert_allclose(preview[-1], per_period * slope[1] / cfg.dz_max_m, rtol=1e-9)
    # the crest: the steps before it rise, after it fall, and the change arrives in the
    # farthest entry first
    crest_step = (path.cum_arc_m[1] - path.start_arc_m) / per_period
    changed = [int(np.argmax(np.abs(preview[:, j] - rising) > 1e-6)) for j in range(P + 1)]
    assert changed == sorted(changed, reverse=True) and changed[0] - changed[-1] == P
    assert abs(changed[1] - crest_step) <= 1.0
    np.testing.assert_allclose(preview[1:, :-1], preview[:-1, 1:], atol=1e-12)


def test_planar_path_has_no_vertical_motion():
    twin = Twin(Cell.build("planar", path_preview_steps=P, **QUIET))
    obs = twin.rollout(EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6)), np.zeros(20))["obs"]
    np.testing.assert_allclose(obs[:, -(P + 1):], 0.0, atol=1e-12)


def test_numpy_and_jax_previews_agree():
    """The shared control functions give the same preview in numpy and jax.numpy, also across
    the crest waypoint."""
    cell = Cell.build("curved", path_preview_steps=P)
    cfg = cell.cfg
    params = EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6))
    states = {xp: control.initial_control_state(control.as_params(params, xp, xp.float32),
                                                cell.consts, cfg, xp) for xp in (np, jnp)}
    for step in (0, 50, 103, 104, 105, 106, 150):
        out = [np.asarray(control.path_preview(s._replace(step=step), cfg, xp))
               for xp, s in states.items()]
        np.testing.assert_allclose(out[0], out[1], atol=2e-4)  # float32 z over 0.4 mm
