"""Surfaces as data: the sampling, the procedural parts' limits and swing, MJX against the twin
on random parts and on a user's blade map, and parts drawn at every reset."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import QUIET, WRAPPED_BATCH, stack_params
from grind_mjx import control
from grind_mjx.task import surfaces
from grind_mjx.twin.cell import Cell
from grind_mjx.control import EpisodeParams
from grind_mjx.control.streams import episode_set
from grind_mjx.twin.twin import Twin
from grind_mjx.task.workpieces import CURVED_RADIUS_M, SURFACE_Z_M
from grind_mjx.task.surfaces import PART_CENTRE_XY_M

BATCH = 3  # the shape the shared mixed rollout is compiled for (conftest.mixed_rollout)
RANDOM_PARTS = 8


def _grid_bank(grid, origin, step):
    return surfaces.SurfaceBank(grid[None], np.asarray([origin], float), np.asarray([step], float),
                                np.asarray([[grid.shape[1], grid.shape[0]]], float))


def test_bicubic_sampling_is_exact_on_a_quadratic_and_its_slope_matches():
    xs, ys = np.linspace(0.4, 0.6, 41), np.linspace(-0.05, 0.05, 21)
    f = lambda x, y: 0.15 + 0.3 * (x - 0.5) ** 2 - 0.2 * (x - 0.5) * y + 0.1 * y  # noqa: E731
    bank = _grid_bank(f(xs[None, :], ys[:, None]), (0.4, -0.05), (0.005, 0.005))
    zero = surfaces.zero_relief(np)
    for x, y in [(0.4613, 0.0121), (0.5, 0.0), (0.5721, -0.0333)]:
        h, hx, hy = surfaces.height(bank, 0, zero, x, y, np)
        assert abs(h - f(x, y)) < 1e-9
        eps = 1e-6
        assert abs(hx - (f(x + eps, y) - f(x - eps, y)) / (2 * eps)) < 1e-6
        assert abs(hy - (f(x, y + eps) - f(x, y - eps)) / (2 * eps)) < 1e-6


def test_curved_part_touches_where_the_cylinder_does():
    """The curved part as a 1 mm grid: the head's touch height is the analytic cylinder's."""
    cell = Cell.build("curved")
    r = cell.consts.head_radius_m
    for x in (0.43, 0.47, 0.5, 0.56):
        expected = (SURFACE_Z_M - CURVED_RADIUS_M
                    + np.sqrt((CURVED_RADIUS_M + r) ** 2 - (x - PART_CENTRE_XY_M[0]) ** 2) - r)
        got = surfaces.touch_tcp_z(cell.consts.bank, 0, surfaces.zero_relief(np), x, 0.0, r, np)
        assert abs(got - expected) < 2e-7, (x, got - expected)


def _relief_and_radius(bank, relief, cfg):
    """(height range m, smallest radius of curvature m, heights (41, 81) m) over the part's
    extent, sampled."""
    pc = cfg.procedural
    gx = PART_CENTRE_XY_M[0] + np.linspace(-pc.extent_x_m / 2, pc.extent_x_m / 2, 81)
    gy = PART_CENTRE_XY_M[1] + np.linspace(-pc.extent_y_m / 2, pc.extent_y_m / 2, 41)
    h = surfaces.height(bank, 0, relief, *np.meshgrid(gx, gy), np)[0]
    hxx = np.gradient(np.gradient(h, gx, axis=1), gx, axis=1)
    hyy = np.gradient(np.gradient(h, gy, axis=0), gy, axis=0)
    return np.ptp(h), 1.0 / max(np.abs(hxx).max(), np.abs(hyy).max()), h


@pytest.mark.parametrize("max_relief, min_radius", [
    (0.015, 0.05),  # the defaults in the fast tier; other limits in the full suite
    pytest.param(0.013, 0.08, marks=pytest.mark.slow),
    pytest.param(0.03, 0.09, marks=pytest.mark.slow)])
def test_procedural_parts_stay_within_their_limits_and_swing(max_relief, min_radius):
    """Relief <= its limit, curvature radius >= its limit, and the taught chords miss the
    surface by enough to swing the open-loop force by >= 50 % of the target (nominal k)."""
    cell = Cell.build("procedural", **{"procedural.max_relief_m": max_relief,
                                       "procedural.min_radius_m": min_radius})
    cfg = cell.cfg
    travel = cfg.episode_travel_m
    needed = 0.5 * cfg.target_force_n / cfg.stiffness_nominal_n_per_m
    shapes = []
    for p in episode_set(cell, 12, "user", 0):
        p = control.as_params(p, np, np.float64)
        span, radius, h = _relief_and_radius(cell.consts.bank, p.relief, cfg)
        assert span <= max_relief + 1e-9 and radius >= 0.97 * min_radius, (span, radius)
        path = control.episode_path(cell.consts, p, np)
        arcs = path.start_arc_m + np.linspace(0.0, travel, 81)
        chord = np.array([control.path_point(path.waypoints_m, path.cum_arc_m, a, np) for a in arcs])
        surface = control.touch_tcp_z(cell.consts, p, chord[:, 0], chord[:, 1], np)
        assert np.max(np.abs(surface - chord[:, 2])) >= needed
        shapes.append(h - h.mean())
    for a, b in zip(shapes, shapes[1:]):  # the parts differ
        assert np.max(np.abs(a - b)) > 0.001


def test_open_loop_force_swings_on_procedural_parts():
    """In the twin, without control, the force on a random part swings by >= 50 % of the
    target somewhere along its path (nominal stiffness)."""
    cell = Cell.build("procedural", **QUIET)
    cfg, twin = cell.cfg, Twin(cell)
    for p in episode_set(cell, 3, "user", 1):
        p = p._replace(offset_m=0.0, stiffness_n_per_m=cfg.stiffness_nominal_n_per_m)
        force = twin.rollout(p, np.zeros(cfg.episode_steps))["normal_force_n"][10:]
        assert np.max(np.abs(force - cfg.target_force_n)) >= 0.5 * cfg.target_force_n


def _compare(mixed_rollout, cell, episodes, actions):
    """MJX-vs-twin normal-force RMS (N) of each episode, in batches of BATCH."""
    _, rollout = mixed_rollout
    twin = Twin(cell)
    count = len(episodes)
    pad = -count % BATCH  # whole batches: repeat the last episode, drop its results
    episodes, actions = list(episodes) + [episodes[-1]] * pad, list(actions) + [actions[-1]] * pad
    out = []
    for start in range(0, len(episodes), BATCH):
        chunk = episodes[start:start + BATCH]
        acts = actions[start:start + BATCH]
        trace = rollout(stack_params(chunk), jnp.asarray(np.stack(acts), jnp.float32),
                        jax.random.split(jax.random.PRNGKey(start), BATCH))
        for i, p in enumerate(chunk):
            ref = twin.rollout(p, acts[i])["normal_force_n"]
            assert len(ref) == cell.cfg.episode_steps and ref.min() > 0.5  # stays in contact
            mjx = np.asarray(trace["normal_force_n"][i])
            out.append(float(np.sqrt(np.mean((mjx - ref) ** 2))))
    return np.array(out[:count])


def _dz_pair(steps):
    """A zero and a varying dz sequence (about +-1 mm, staying in contact)."""
    t = np.arange(steps)
    return [np.zeros(steps), 0.3 * np.sin(2 * np.pi * t / 60)]


def test_mjx_matches_twin_on_random_parts(quiet_cells, mixed_rollout):
    cell = quiet_cells["mixed"]
    drawn = episode_set(cell, RANDOM_PARTS, "user", 2, part="procedural")
    episodes, actions = [], []
    for p in drawn:  # pressed a little, so that every part stays in contact
        for dz in _dz_pair(cell.cfg.episode_steps):
            episodes.append(p._replace(offset_m=0.002, stiffness_n_per_m=2500.0))
            actions.append(dz)
    rms = _compare(mixed_rollout, cell, episodes, actions)
    assert np.all(rms <= 0.02 * cell.cfg.target_force_n), rms.round(4)


def test_mjx_matches_twin_on_a_users_blade_map(quiet_cells, mixed_rollout):
    """161 x 81 cells, 12 mm of relief: the bar the height-field contact missed (0.37-0.52 N)."""
    cell = quiet_cells["mixed"]
    blade = cell.part_index("heightmap")
    assert cell.parts[blade].grid_m.shape == (81, 161) and np.ptp(cell.parts[blade].grid_m) >= 0.01
    base = EpisodeParams(0.002, 2500.0, 0.3, 10.0, np.zeros(6), part=blade)
    episodes = [base, base, base._replace(stiffness_n_per_m=1500.0, friction=0.45)]
    dz = _dz_pair(cell.cfg.episode_steps)
    rms = _compare(mixed_rollout, cell, episodes, [dz[0], dz[1], dz[1]])
    assert np.all(rms <= 0.02 * cell.cfg.target_force_n), rms.round(4)


def test_resets_draw_different_parts_in_one_batch(wrapped_mixed):
    env, _, reset, step = wrapped_mixed
    state = reset(jax.random.split(jax.random.PRNGKey(7), WRAPPED_BATCH))
    first = state.info["control"].params
    assert len(set(np.asarray(first.part).tolist())) >= 3  # one batch holds different parts
    for _ in range(3):  # the third step ends every episode and resets it
        state = step(state, jnp.zeros((WRAPPED_BATCH, 1)))
    second = state.info["control"].params
    procedural = env.cell.part_index("procedural")
    changed = (np.asarray(second.part) != np.asarray(first.part)) | np.any(
        np.asarray(second.relief) != np.asarray(first.relief), axis=(1, 2))
    assert np.all(changed[np.asarray(first.part) == procedural])  # a new random part each time
    assert np.mean(changed) > 0.5
    again = reset(jax.random.split(jax.random.PRNGKey(7), WRAPPED_BATCH)).info["control"].params
    np.testing.assert_array_equal(np.asarray(again.relief), np.asarray(first.relief))  # seeded


@pytest.mark.parametrize("field, value, message", [
    ("procedural.max_relief_m", 0.05, r"procedural.max_relief_m must be in \(0, 0.03\]"),
    ("procedural.max_relief_m", 0.01, "procedural.max_relief_m .* must be at least 3 x"),
    ("procedural.min_radius_m", 0.01, "procedural.min_radius_m must be >= 0.03"),
    ("procedural.min_radius_m", 2.0, "procedural.min_radius_m .* longer than an episode"),
    ("procedural.min_swing_fraction", 0.0, "procedural.min_swing_fraction must be > 0"),
])
def test_procedural_limits_out_of_range_are_refused(field, value, message):
    with pytest.raises(ValueError, match=message):
        Cell.build("procedural", **{field: value})
