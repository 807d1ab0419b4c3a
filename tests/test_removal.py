"""Material removal (`grind_mjx.control.removal`): the closed form of a pass on flat stock,
conservation of volume in both engines, the contact's feedback, the feed ramp, and MJX against
the twin."""

import numpy as np
import pytest

import grind_mjx
from grind_mjx import control
from grind_mjx.control import removal, removal_grid
from grind_mjx.control.streams import episode_set
from grind_mjx.evaluation import removal_metrics
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

from conftest import MIXED_PARTS, QUIET, UR_APPROACH_M_PER_S, removal_on

HEAD_RADIUS_M = 0.015
"""The grinding head's radius in the cell's model (m)."""


@pytest.fixture(scope="module")
def removal_cells(blade_part):
    """Noise-free one-part cells with removal on."""
    return {wp: Cell.build(wp, heightmap=blade_part, **removal_on(), **QUIET)
            for wp in MIXED_PARTS}


def straight_pass(cfg, force_n, cell_m, periods=200):
    """A pass along +x on flat stock at constant force and feed through `removal.remove`:
    (RemovalState, cell centres' y (Gy,), column index at x = 0.05 m)."""
    origin = np.array([0.0, -0.01 + 0.37 * cell_m])  # the centre line off the cells' centres
    shape = (int(0.02 / cell_m), int(0.1 / cell_m))
    state = removal.initial_removal_state((), shape, np)
    step = cfg.feed_speed_m_per_s * cfg.control_period_s
    up = np.array([0.0, 0.0, 1.0])
    window = removal.window_shape(shape, cfg, HEAD_RADIUS_M)
    for k in range(periods):
        start, end = np.array([0.01 + step * k, 0, 0]), np.array([0.01 + step * (k + 1), 0, 0])
        state = removal.remove(state, origin, window, start, end, up, up, force_n,
                               cfg.feed_speed_m_per_s, cfg, HEAD_RADIUS_M, np)
    y = origin[1] + (np.arange(shape[0]) + 0.5) * cell_m
    column = int(round((0.05 - origin[0]) / cell_m))
    return state, y, column


@pytest.mark.parametrize("force_n", (3.0, 10.0, 30.0))
def test_a_pass_on_flat_stock_leaves_the_closed_form_groove(force_n):
    cfg = with_overrides(CellConfig(), removal_on())
    rc, v_f = cfg.removal, cfg.feed_speed_m_per_s
    state, y, column = straight_pass(cfg, force_n, rc.cell_size_m)
    a = float(removal.patch_radius_m(force_n, 0.0, HEAD_RADIUS_M, rc.contact_modulus_pa, np))
    v_c = float(removal.cutting_speed_m_per_s(v_f, cfg, HEAD_RADIUS_M, np))
    depth_m = 3 * rc.preston_coefficient_per_pa * v_c * force_n / (4 * a * v_f)
    area_m2 = rc.preston_coefficient_per_pa * v_c * force_n / v_f
    profile = state.depth_m[:, column]
    np.testing.assert_allclose(profile.sum() * rc.cell_size_m, area_m2, rtol=0.03)
    # the centre line's depth from the profile's parabola (the cells straddle the line)
    near = np.abs(y) < 0.7 * a
    centre = np.polyfit(y[near], profile[near], 2)[-1]
    np.testing.assert_allclose(centre, depth_m, rtol=0.03)
    assert np.all(profile[np.abs(y) > a + rc.cell_size_m] == 0.0)  # nothing outside the patch
    assert 0.5e-6 < depth_m < 20e-6  # micrometres, as the estimate
    np.testing.assert_allclose(state.depth_m.sum() * rc.cell_size_m ** 2, state.volume_m3,
                               rtol=1e-9)


def test_the_numpy_window_holds_every_cell_a_period_touches():
    """numpy sizes a period's window by its patch (`removal_grid.numpy_window`) where jax
    compiles the largest patch's: every cell it leaves out has zero weight, for the swept
    patch and for the trailing depth's bilinear read, at any force up to the safety limit,
    on any segment, also at the grid's edge."""
    cfg = with_overrides(CellConfig(), removal_on())
    cell = cfg.removal.cell_size_m
    shape, origin = (40, 60), np.zeros(2)
    depth = np.random.default_rng(0).uniform(0.0, 1e-6, shape)
    full = removal.window_shape(shape, cfg, HEAD_RADIUS_M)
    rng = np.random.default_rng(5)
    longest = 2.0 * cfg.feed_speed_m_per_s * cfg.control_period_s
    for _ in range(200):
        end = rng.uniform([0.0, 0.0], [shape[1] * cell, shape[0] * cell])
        turn = rng.uniform(0.0, 2.0 * np.pi)
        start = end - rng.uniform(0.0, longest) * np.array([np.cos(turn), np.sin(turn)])
        radius = removal.patch_radius_m(rng.uniform(0.0, cfg.safety_force_n),
                                        rng.uniform(-20.0, 20.0), HEAD_RADIUS_M,
                                        cfg.removal.contact_modulus_pa, np)
        move = end - start
        move_len = np.sqrt((move * move).sum())
        trail = end - (radius + cell) / max(move_len, removal.MIN_SEGMENT_M) * move
        reach = float(radius + max(move_len, 2.0 * cell))
        small = removal_grid.numpy_window(full, reach, cell)
        assert small[0] <= full[0] and small[1] <= full[1]
        sums = []
        for window in (full, small):
            index, x, y = removal_grid.cells_around(depth, origin, end, window, cell, np)
            weights = removal.patch_weights(x, y, start, end, radius, np)
            hat = (np.maximum(1.0 - np.abs(x - trail[0]) / cell, 0.0)
                   * np.maximum(1.0 - np.abs(y - trail[1]) / cell, 0.0))
            sums.append([weights.sum(), (hat * depth[index]).sum(), hat.sum()])
        np.testing.assert_allclose(sums[1], sums[0], rtol=1e-12, atol=1e-300)


def test_hertz_radius_and_cutting_speed():
    cfg = with_overrides(CellConfig(), removal_on(lead_angle_deg=90.0))
    e_star = cfg.removal.contact_modulus_pa
    a = removal.patch_radius_m(10.0, 0.0, HEAD_RADIUS_M, e_star, np)
    np.testing.assert_allclose(a, (3 * 10.0 * HEAD_RADIUS_M / (4 * e_star)) ** (1 / 3))
    # a convex part of the head's radius halves R*
    np.testing.assert_allclose(removal.patch_radius_m(10.0, 1 / HEAD_RADIUS_M, HEAD_RADIUS_M,
                                                      e_star, np), a * 0.5 ** (1 / 3))
    # at a lead of 90 degrees the head cuts with its equator: omega R, plus the feed across
    speed = cfg.spindle_speed_rad_per_s * HEAD_RADIUS_M
    np.testing.assert_allclose(removal.cutting_speed_m_per_s(0.02, cfg, HEAD_RADIUS_M, np),
                               np.hypot(speed, 0.02))


@pytest.mark.parametrize("part", MIXED_PARTS)
def test_the_twin_conserves_volume(removal_cells, part):
    cell = removal_cells[part]
    params = episode_set(cell, 1, "evaluation", 0)[0]
    trace = Twin(cell).rollout(params, np.zeros(cell.cfg.episode_steps))
    expected = (cell.cfg.removal.preston_coefficient_per_pa * cell.cfg.control_period_s
                * np.sum(np.maximum(trace["normal_force_n"], 0) * trace["cutting_speed_m_per_s"]))
    assert expected > 1e-11  # it cut
    np.testing.assert_allclose(trace["removed_volume_m3"], expected, rtol=0.01)
    # and the grid holds it: the patch never left it
    grid_volume = trace["removal_depth_m"].sum() * trace["removal_cell_m"] ** 2
    np.testing.assert_allclose(grid_volume, expected, rtol=0.01)


def test_the_contact_sees_the_part_less_its_groove():
    """With a large k_p the head grinds tens of micrometres; the force then falls by the spring's
    force over the depth under the head (less, by the one period the feedback lags)."""
    on = Cell.build("planar", **removal_on(preston_coefficient_per_pa=2e-10), **QUIET)
    off = Cell.build("planar", **QUIET)
    params = grind_mjx.sample_params(on, 0)
    twin = Twin(on)
    ground = twin.rollout(params, np.zeros(200))
    plain = Twin(off).rollout(params, np.zeros(200))
    state = twin.state
    depth = removal.depth_under_head(state.removal, on.consts.removal_origin_xy_m[0],
                                     on.consts.removal_window_m.shape, state.plate_point,
                                     on.cfg, np)
    k = float(params.stiffness_n_per_m)
    arm_k = on.consts.arm_tcp_stiffness_n_per_m
    spring = depth * k * arm_k / (k + arm_k)
    drop = plain["normal_force_n"][-1] - ground["normal_force_n"][-1]
    assert depth > 10e-6
    assert 0.6 * spring < drop < 1.05 * spring
    # removal off: nothing of it in the trace
    assert "removal_depth_m" not in plain and "cutting_speed_m_per_s" not in plain


def test_the_feed_ramp_starts_and_stops_at_rest():
    cfg = with_overrides(CellConfig(), {"feed_acceleration_m_per_s2": 0.1}).validate()
    periods = np.arange(cfg.episode_steps + 1, dtype=float)
    arc = control.path_arc_m(0.03, periods, cfg, np)
    speed = control.feed_speed_m_per_s(periods[1:], cfg, np)
    assert arc[0] == 0.03 and speed[0] < 0.1 * cfg.feed_speed_m_per_s
    assert speed[-1] < 0.1 * cfg.feed_speed_m_per_s
    np.testing.assert_allclose(speed[cfg.episode_steps // 2], cfg.feed_speed_m_per_s)
    np.testing.assert_allclose(arc[-1] - arc[0], cfg.episode_travel_m, rtol=1e-12)
    assert np.all(np.diff(arc) > 0)
    # without a ramp: the arithmetic the path always had, to the bit
    plain = CellConfig()
    np.testing.assert_array_equal(
        control.path_arc_m(0.03, periods, plain, np),
        0.03 + plain.feed_speed_m_per_s * plain.control_period_s * periods)


def test_the_ramp_leaves_dwell_marks():
    """Under a constant press the slow feed of the ramp up removes more per millimetre (the
    patch, 2 mm across, spreads what the ramp's 2 mm would gather)."""
    cell = Cell.build("planar", feed_acceleration_m_per_s2=0.1, **removal_on(), **QUIET)
    trace = Twin(cell).rollout(grind_mjx.sample_params(cell, 0), np.zeros(200))
    speed = trace["cutting_speed_m_per_s"]
    assert speed.min() < speed.max()  # the feed's share of the cutting speed changes
    path = control.episode_path(cell.consts, control.nominal_params(0), np)
    x0, y0 = cell.consts.removal_origin_xy_m[0]
    h = cell.cfg.removal.cell_size_m

    def depth_at(periods):
        p = control.path_point(path.waypoints_m, path.cum_arc_m,
                               control.path_arc_m(path.start_arc_m, periods, cell.cfg, np), np)
        return trace["removal_depth_m"][int((p[1] - y0) / h), int((p[0] - x0) / h)]

    # where the head gathers speed, against the steady middle: 1.5x measured
    assert max(depth_at(k) for k in range(16)) > 1.3 * depth_at(100)


def test_the_trailing_depth_is_what_the_pass_leaves(removal_cells):
    """The depth just behind the patch, read every period for the depth reward, is the depth
    the finished pass shows there: the head no longer changes it."""
    cell = removal_cells["curved"]
    params = episode_set(cell, 1, "evaluation", 0)[0]
    trace = Twin(cell).rollout(params, np.zeros(cell.cfg.episode_steps))
    trailing = trace["trailing_depth_m"][20:-20]
    _, centre = removal_metrics.centre_line(cell, params, trace["removal_depth_m"],
                                            trace["removal_origin_xy_m"],
                                            float(trace["removal_cell_m"]))
    steady = centre[len(centre) // 4: -len(centre) // 4]
    assert np.min(trailing) > 0.9 * np.min(steady) and np.max(trailing) < 1.1 * np.max(steady)


def test_the_depth_reward_and_the_feed_observation():
    cell = Cell.build("planar", feed_acceleration_m_per_s2=0.1, observe_feed_speed=True,
                      reward_scales=(("force_error", 0.0), ("termination", 1.0),
                                     ("depth_error", 1.0)), **removal_on(), **QUIET)
    assert cell.cfg.observation_layout[-1] == "feed/feed_speed"
    twin = Twin(cell)
    trace = twin.rollout(grind_mjx.sample_params(cell, 0), np.zeros(200))
    feed = trace["obs"][:, -1]
    assert feed[0] < 0.2 and np.isclose(feed[100], 1.0) and feed[-1] < 0.2
    h_star = removal.target_depth_m(cell.cfg.target_force_n, cell.cfg, HEAD_RADIUS_M, np)
    expected = -np.abs(trace["trailing_depth_m"] - h_star) / h_star
    rewards = trace["reward"]
    assert np.all(rewards[:5] == 0.0)  # before the head has ground a patch's diameter
    np.testing.assert_allclose(rewards[40:], expected[40:], rtol=1e-9)
    with pytest.raises(ValueError, match="depth_error needs removal.enabled"):
        Cell.build("planar", reward_scales=(("force_error", 1.0), ("termination", 1.0),
                                            ("depth_error", 1.0)))


def test_the_overcut_reward_counts_the_start_dwell_as_it_forms():
    """Pressed at the target force while the feed ramps up from rest, the cells under the head
    pass the target depth in the first periods, where the depth term is still 0: the overcut
    term is -(h_peak - h*) / h* there. The deepest cell any period ground is the grid's deepest."""
    scales = (("force_error", 0.0), ("termination", 1.0), ("overcut", 1.0))
    cell = Cell.build("planar", feed_acceleration_m_per_s2=0.1, reward_scales=scales,
                      initial_offset_range_m=0.0, **removal_on(), **QUIET)
    params = grind_mjx.sample_params(cell, 0)._replace(stiffness_n_per_m=2000.0)  # 10 N
    trace = Twin(cell).rollout(params, np.zeros(200))
    h_star = removal.target_depth_m(cell.cfg.target_force_n, cell.cfg, HEAD_RADIUS_M, np)
    peak = trace["peak_depth_m"]
    expected = -np.minimum(np.maximum(peak - h_star, 0.0) / h_star, cell.cfg.max_step_penalty)
    np.testing.assert_allclose(trace["reward"], expected, rtol=1e-12, atol=1e-15)
    assert trace["reward"][:20].min() < -0.2  # the start's dwell mark, at rest
    assert np.all(trace["reward"][40:120] == 0.0)  # the steady groove before the corner, at h*
    assert peak.max() == trace["removal_depth_m"].max()
    with pytest.raises(ValueError, match="overcut needs removal.enabled"):
        Cell.build("planar", reward_scales=scales)


@pytest.mark.parametrize("field, value, words", [
    ("removal.lead_angle_deg", 0.0, "(0, 90]"),
    ("removal.cell_size_m", 0.01, "(0, 0.002]"),
    ("removal.preston_coefficient_per_pa", -1.0, "> 0"),
    ("removal.enabled", "yes", "True or False"),
    ("removal.target_depth_um", -1.0, ">= 0 um"),
    ("feed_acceleration_m_per_s2", 0.001, "reach feed_speed_m_per_s"),
    ("observe_depth_force_error", True, "needs observe_part_normal and removal.schedule_force"),
])
def test_bad_removal_config_names_the_field(field, value, words):
    with pytest.raises(ValueError, match=field) as err:
        with_overrides(CellConfig(), {field: value}).validate()
    assert words in str(err.value)


def test_mjx_and_the_twin_grind_the_same_groove(ur_removal_rollout):
    """On every kind of part (the UR5e-class arm, randomised, which shares the program with its
    own check): the grids within 2 % RMS of the mean depth, the volumes within 1 %, the force
    for the depth within 0.05 %, and the guarded approach's periods the same."""
    import jax

    from conftest import stack_params

    cell, rollout = ur_removal_rollout
    drawn = episode_set(cell, 24, "evaluation", 0)
    params = [next(p for p in drawn if int(p.part) == i) for i in range(len(MIXED_PARTS))]
    # the planar pass starts 3 mm off the part: the guarded approach lands it
    params[0] = params[0]._replace(offset_m=-(cell.cfg.target_force_n
                                              / cell.cfg.stiffness_nominal_n_per_m + 0.003))
    steps = cell.cfg.episode_steps
    dz = np.zeros((len(params), steps), np.float32)
    mjx = rollout(stack_params(params), dz, jax.random.split(jax.random.PRNGKey(0), len(params)))
    approach = UR_APPROACH_M_PER_S * cell.cfg.control_period_s / cell.cfg.dz_max_m
    layout = cell.cfg.observation_layout
    normal = [layout.index(k) for k in ("normal_x[0]", "normal_y[0]", "F_normal[0]/F_max")]
    preview = cell.cfg.path_preview_steps
    wanted = [layout.index(f"F_depth[{j}]/F_target") for j in (0, preview)]
    error = layout.index("tanh(10 (F_normal[0]/F_depth[-1] - 1))")
    for i, p in enumerate(params):
        twin = Twin(cell).rollout(p, dz[i].astype(np.float64))
        # the same periods of approach in both engines: several where the pass starts off the
        # part, the first alone where it starts pressed
        np.testing.assert_allclose(np.asarray(mjx["action"][i]), twin["action"], atol=1e-6)
        approached = int(np.sum(twin["action"] == approach))
        assert approached > 5 if i == 0 else approached == 1, (MIXED_PARTS[i], approached)
        # the force for the depth (the furthest ahead), from the same part model: within
        # 0.05 % (float32's slopes round the normal's turn over the curvature's base)
        np.testing.assert_allclose(np.asarray(mjx["obs"][i, :, wanted[1]]),
                                   twin["obs"][:, wanted[1]], rtol=5e-4, atol=1e-5)
        # the part's normal under the head, as both engines' sensors see it: the same tilt,
        # and (noise-free) the very force that grinds along it, in the observation that
        # follows the period (the traces' obs[0] is the reset's)
        for engine in (twin, {k: np.asarray(v[i]) for k, v in mjx.items()}):
            np.testing.assert_allclose(engine["obs"][1:, normal[2]] * cell.cfg.force_limit_n,
                                       engine["normal_force_n"][:-1], atol=2e-4)
            # that force against the F* the observation before announced for its period
            ratio = (engine["obs"][1:, normal[2]] * cell.cfg.force_limit_n
                     / (engine["obs"][:-1, wanted[0]] * p.target_force_n))
            np.testing.assert_allclose(engine["obs"][1:, error], np.tanh(10.0 * (ratio - 1.0)),
                                       atol=1e-4)
        np.testing.assert_allclose(np.asarray(mjx["obs"][i][:, normal[:2]]),
                                   twin["obs"][:, normal[:2]], atol=2e-3)
        if MIXED_PARTS[i] != "planar":  # a part that slopes under the head tilts the normal
            assert np.abs(twin["obs"][:, normal[:2]]).max() > 0.02, MIXED_PARTS[i]
        ground = twin["removal_depth_m"] > 0.05 * twin["removal_depth_m"].max()
        mean_depth = twin["removal_depth_m"][ground].mean()
        rms = np.sqrt(np.mean((np.asarray(mjx["removal_depth_m"][i]) - twin["removal_depth_m"])
                              [ground] ** 2))
        assert rms <= 0.02 * mean_depth, (MIXED_PARTS[i], rms / mean_depth)
        np.testing.assert_allclose(float(mjx["removed_volume_m3"][i]),
                                   twin["removed_volume_m3"], rtol=0.01)
        np.testing.assert_allclose(np.asarray(mjx["removal_origin_xy_m"][i]),
                                   twin["removal_origin_xy_m"], atol=1e-6)


def test_mjx_conserves_volume_and_stops_grinding_where_an_episode_ends(ur_removal_rollout):
    """On every kind of part MJX's removed volume (and its grid's) is k_p sum(F_n v_c dt)
    within 1 %, the sum taken up to the episode's end. The curved episode, full press at
    30,000 N/m, hits the safety limit early: MJX steps it on (a rollout does not reset) but its
    grid stays where the episode ended."""
    import jax

    from conftest import stack_params

    cell, rollout = ur_removal_rollout
    drawn = episode_set(cell, 24, "evaluation", 0)
    params = [next(p for p in drawn if int(p.part) == i) for i in range(len(MIXED_PARTS))]
    params[1] = params[1]._replace(stiffness_n_per_m=30_000.0)
    steps = cell.cfg.episode_steps
    dz = np.zeros((len(params), steps), np.float32)
    dz[1] = 1.0
    mjx = {k: np.asarray(v) for k, v in rollout(
        stack_params(params), dz, jax.random.split(jax.random.PRNGKey(0), len(params))).items()}
    ended = [int(np.argmax(d)) if d.any() else steps - 1 for d in mjx["done"]]
    assert ended[1] < steps // 2 and ended[0] == steps - 1, ended
    for i, end in enumerate(ended):
        f, v = mjx["normal_force_n"][i, :end + 1], mjx["cutting_speed_m_per_s"][i, :end + 1]
        expected = (cell.cfg.removal.preston_coefficient_per_pa * cell.cfg.control_period_s
                    * np.sum(np.maximum(f, 0.0) * v))
        assert expected > 1e-11, MIXED_PARTS[i]
        np.testing.assert_allclose(mjx["removed_volume_m3"][i], expected, rtol=0.01)
        grid = mjx["removal_depth_m"][i].sum(dtype=np.float64) * mjx["removal_cell_m"][i] ** 2
        np.testing.assert_allclose(grid, expected, rtol=0.01)
        # the deepest cell ever ground is the grid's deepest: the overcut term sees every gouge
        np.testing.assert_allclose(mjx["peak_depth_m"][i, :end + 1].max(),
                                   mjx["removal_depth_m"][i].max(), rtol=1e-5)


def test_the_batched_twin_grinds_as_the_single_twin(removal_cells):
    """BatchTwin keeps each episode's grid where the episode ended: the single twin's grid,
    also for an episode pressed into the safety limit early (its grid stops there). To
    rounding, not bit for bit: numpy sizes a period's window by the largest patch it holds,
    one episode's or the batch's, and the sums over the cells go in another order."""
    from grind_mjx.twin.batch_twin import BatchTwin

    cell = removal_cells["curved"]
    params = episode_set(cell, 2, "evaluation", 0)
    params = params + [params[0]._replace(stiffness_n_per_m=30_000.0)]
    dz = np.zeros(cell.cfg.episode_steps)

    def act(obs, memory):  # no control, full press in the stiff episode
        return np.where(np.arange(len(obs))[:, None] == len(obs) - 1, 1.0, 0.0), memory

    got = BatchTwin(cell, nsim=4).run(act, params)
    assert np.isnan(got["normal_force_n"][-1, -1])  # the stiff episode ended early
    for i, p in enumerate(params):
        actions = np.full_like(dz, 1.0) if i == len(params) - 1 else dz
        want = Twin(cell, scalar_surface=False).rollout(p, actions)
        # rounding: the sums' other order, carried through 200 periods of contact, moves a
        # cell by up to 2.4e-8 of the deepest one's depth on some hosts' BLAS kernels, many
        # ulps of a shallow cell's at the groove's edge
        np.testing.assert_allclose(got["removal_depth_m"][i], want["removal_depth_m"],
                                   rtol=1e-12, atol=1e-7 * want["removal_depth_m"].max())
        np.testing.assert_allclose(got["removed_volume_m3"][i], want["removed_volume_m3"],
                                   rtol=1e-12)
