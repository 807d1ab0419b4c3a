"""The sensor's realism: a delay of whole control periods, a drifting bias, their per-episode
draws, the known delay as an input, and episodes re-taught for their stiffness (the adaptive
setup's starts). MJX's agreement on a delayed, drifting episode is in tests/test_mjx_env.py."""

import jax.numpy as jnp
import numpy as np
import pytest

from conftest import QUIET
from grind_mjx import control
from grind_mjx.control import streams
from grind_mjx.training import presets
from grind_mjx.twin.cell import Cell
from grind_mjx.task.config import MAX_SENSOR_DELAY_STEPS, CellConfig
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin

ACTIONS = 0.4 * np.sin(np.arange(60) / 6.0)
"""An open-loop dz sequence that keeps the head in contact while the force moves."""


@pytest.fixture(scope="module")
def quiet_twin():
    return Twin(Cell.build("planar", **QUIET))


def _obs(twin, **fields):
    params = EpisodeParams(0.002, 2500.0, 0.3, 10.0, np.zeros(6))._replace(**fields)
    return twin.rollout(params, ACTIONS)["obs"]


@pytest.mark.parametrize("delay", [1, 2, 4])
def test_a_delayed_sensor_delivers_the_reading_of_delay_periods_before(quiet_twin, delay):
    on_time, late = _obs(quiet_twin), _obs(quiet_twin, sensor_delay_steps=delay)
    np.testing.assert_array_equal(late[delay:, :6], on_time[:-delay, :6])
    np.testing.assert_array_equal(late[:delay, :6], 0.0)  # the tared reading until then
    assert np.abs(on_time[delay:, 2]).max() > 0.1  # a real force to delay


def test_the_known_delay_is_the_last_input_and_changes_nothing_else():
    """With `observe_sensor_delay` every mode's observation ends with the episode's delay over
    MAX_SENSOR_DELAY_STEPS, in numpy and in JAX; the rest of it is the observation without."""
    history = 7 * CellConfig().history_length
    for mode, base in (("paper", 6), ("extended", 8), ("history", history)):
        cfg = CellConfig(observation_mode=mode, observe_sensor_delay=True, path_preview_steps=1)
        assert cfg.observation_size == len(cfg.observation_layout) == base + 2 + 1
        assert cfg.observation_layout[-3:] == (
            "path_dz[-1]/dz_max", "path_dz[0]/dz_max", "sensor_delay/max_delay")
    plain = Twin(Cell.build("planar", **QUIET))
    told = Twin(Cell.build("planar", observe_sensor_delay=True, **QUIET))
    for delay in (0, 2, MAX_SENSOR_DELAY_STEPS):
        without, with_delay = _obs(plain, sensor_delay_steps=delay), _obs(
            told, sensor_delay_steps=delay)
        np.testing.assert_array_equal(with_delay[:, :-1], without)
        np.testing.assert_array_equal(with_delay[:, -1], delay / MAX_SENSOR_DELAY_STEPS)
    params = EpisodeParams(0.0, 2000.0, 0.3, 10.0, np.zeros(6))._replace(sensor_delay_steps=3)
    obs = {}
    for xp in (np, jnp):
        state = control.initial_control_state(control.as_params(params, xp, xp.float32),
                                              told.cell.consts, told.cfg, xp)
        obs[xp] = np.asarray(control.observe(xp.zeros(6, dtype=xp.float32), state, told.cfg,
                                             xp))
    np.testing.assert_allclose(obs[np], obs[jnp], atol=1e-7)
    assert obs[jnp][-1] == pytest.approx(3 / MAX_SENSOR_DELAY_STEPS)


def test_the_part_normal_observation_reads_the_force_that_grinds():
    """On the curved part, with friction, the tool is tilted to the part's normal: the
    sensor's z reads the normal force plus friction's share along the tool, 0.2 N and more
    off at 10 N, while the force along the observed normal is the normal force itself (noise
    free); the rest of the observation is the one without."""
    plain = Twin(Cell.build("curved", **QUIET))
    told = Twin(Cell.build("curved", observe_part_normal=True, **QUIET))
    layout = told.cfg.observation_layout
    assert layout[-3:] == ("normal_x[0]", "normal_y[0]", "F_normal[0]/F_max")
    assert told.cfg.observation_size == plain.cfg.observation_size + 3
    params = EpisodeParams(0.0, 2000.0, 0.5, 10.0, np.zeros(6))
    trace, without = told.rollout(params, np.zeros(200)), plain.rollout(params, np.zeros(200))
    np.testing.assert_array_equal(trace["obs"][:, :-3], without["obs"])
    obs, normal_force = trace["obs"][1:], trace["normal_force_n"][:-1]  # obs[0]: the reset's
    f_max = told.cfg.force_limit_n
    np.testing.assert_allclose(obs[:, -1] * f_max, normal_force, atol=1e-9)
    pressed = normal_force > 5.0
    sensor_z = obs[:, layout.index("Fz/F_max[0]")] * f_max
    assert np.abs(sensor_z - normal_force)[pressed].max() > 0.2
    assert np.hypot(obs[:, -3], obs[:, -2])[pressed].max() > 0.05  # tilted by 3 degrees +


@pytest.mark.parametrize("value", [1, "yes", None])
def test_bad_observe_sensor_delay(value):
    with pytest.raises(ValueError, match="observe_sensor_delay must be true or false"):
        CellConfig(observe_sensor_delay=value).validate()


def test_the_bias_drifts_linearly_at_the_episodes_rate(quiet_twin):
    rate = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.01])  # N/s on Fz, N m/s on Tz
    steady, drifting = _obs(quiet_twin), _obs(quiet_twin, sensor_drift=rate)
    cfg = quiet_twin.cfg
    time_s = np.arange(len(ACTIONS)) * cfg.control_period_s  # obs t is read t periods in
    np.testing.assert_allclose((drifting - steady)[:, 2] * cfg.force_limit_n, 0.5 * time_s,
                               atol=1e-9)
    np.testing.assert_allclose((drifting - steady)[:, 5] * cfg.torque_limit_nm, 0.01 * time_s,
                               atol=1e-9)


def test_delay_and_drift_are_drawn_per_episode_within_the_ranges():
    env, _ = presets.get("adaptive").configs()
    cell = Cell.build("planar", env)
    drawn = streams.episode_set(cell, 300, "validation", 0)
    delays = np.array([int(p.sensor_delay_steps) for p in drawn])
    drift = np.array([p.sensor_drift for p in drawn])
    lo, hi = env.sensor_delay_range_steps
    assert set(delays) == set(range(lo, hi + 1))
    assert all(abs(np.mean(delays == d) - 1 / (hi - lo + 1)) < 0.08 for d in range(lo, hi + 1))
    assert np.all(np.abs(drift[:, :3]) <= env.sensor_drift_range_n_per_s)
    assert drift[:, 2].min() < -0.8 * env.sensor_drift_range_n_per_s < 0 < (
        0.8 * env.sensor_drift_range_n_per_s) < drift[:, 2].max()
    # the default sensor: no delay, no drift, and the other draws as they were before
    plain = streams.episode_set(Cell.build("planar"), 300, "validation", 0)
    assert all(int(p.sensor_delay_steps) == 0 and not np.any(p.sensor_drift) for p in plain)
    np.testing.assert_array_equal([p.friction for p in plain], [p.friction for p in drawn])


def _first_forces(cfg_overrides, stiffness):
    """The first period's force of 6 drawn episodes, on a curved part of `stiffness`."""
    cell = Cell.build("curved", **QUIET, stiffness_range_n_per_m=(stiffness, stiffness),
                      **cfg_overrides)
    twin = Twin(cell)
    return np.array([twin.rollout(p, np.zeros(1))["normal_force_n"][0]
                     for p in streams.episode_set(cell, 6, "tuning", 0)])


def test_reteaching_for_the_stiffness_starts_a_stiff_curved_part_within_the_limit():
    """Taught once for 2,000 N/m, a 30,000 N/m curved part mostly starts past the 100 N limit
    (an episode offset far enough back may still start light); each episode re-taught for its
    stiffness starts near the target, off by the scaled offset (+-10 mm x 2,000 N/m)."""
    taught_once = _first_forces({}, 30_000.0)
    retaught = _first_forces({"reteach_per_stiffness": True}, 30_000.0)
    assert np.median(taught_once) > 100.0, taught_once
    assert np.all(np.abs(retaught - 10.0) < 25.0) and np.std(retaught) > 1.0, retaught


def test_the_sweep_re_teaches_the_drawn_offset_once():
    """The sweep's episodes of a re-teaching config equal those of the plain config: the
    offset is re-taught for the sweep's stiffness from the one drawn, not from one already
    re-taught for the stiffness drawn."""
    from grind_mjx.evaluation.twin_eval import sweep_episodes

    plain = Cell.build("curved", **QUIET)
    retaught = Cell.build("curved", **QUIET, reteach_per_stiffness=True)
    for k in (300.0, 30_000.0):
        a, b = (sweep_episodes(c, k, 0, 4) for c in (plain, retaught))
        np.testing.assert_array_equal([p.offset_m for p in a], [p.offset_m for p in b])
