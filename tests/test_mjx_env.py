"""The MJX environment: agreement with the twin, per-env stiffness, randomisation, safety."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import CALIBRATION_TOLERANCE, PATH_PREVIEW_STEPS, WRAPPED_BATCH, stack_params
from grind_mjx.control import EpisodeParams
from grind_mjx.twin.twin import Twin
from grind_mjx.task.workpieces import SURFACE_Z_M

BATCH = 3


def _episodes(cfg):
    k = cfg.stiffness_nominal_n_per_m
    return [EpisodeParams(0.004, 1300.0, 0.25, 10.0, np.zeros(6)),
            EpisodeParams(-0.003, 3500.0, 0.45, 10.0, np.zeros(6)),
            EpisodeParams(0.0, k, 0.3, 10.0, np.zeros(6), sensor_delay_steps=2,
                          sensor_drift=np.array([0.05, -0.05, 0.2, 0.0, 0.0, 0.001]))]


def _actions(seed=0):
    """A dz sequence that moves the head up and down by about +-1 mm without drifting away."""
    rng = np.random.default_rng(seed)
    t = np.arange(200)
    return np.clip(0.3 * np.sin(2 * np.pi * t / 50 + seed) + 0.05 * rng.normal(size=200), -1, 1)


@pytest.mark.parametrize("workpiece", ["planar", "curved"])
def test_mjx_matches_plain_mujoco(batched_rollouts, workpiece):
    """Same dz sequences, same episodes (one with a delayed, drifting sensor): RMS force
    difference <= 2 % of the target, and the observations agree as closely."""
    env, rollout = batched_rollouts[workpiece]
    episodes = _episodes(env.cfg)
    actions = np.stack([_actions(i) for i in range(BATCH)])
    trace = rollout(stack_params(episodes), jnp.asarray(actions, jnp.float32),
                    jax.random.split(jax.random.PRNGKey(0), BATCH))
    twin = Twin(env.cell)
    for i, params in enumerate(episodes):
        ref = twin.rollout(params._replace(part=env.cell.part_index(workpiece)), actions[i])
        assert len(ref["normal_force_n"]) == 200 and not np.any(np.asarray(trace["done"][i]))
        mjx_force = np.asarray(trace["normal_force_n"][i])
        rms = np.sqrt(np.mean((mjx_force - ref["normal_force_n"]) ** 2))
        assert rms <= 0.02 * env.cfg.target_force_n, (i, rms)
        obs_rms = np.sqrt(np.mean((np.asarray(trace["obs"][i]) - ref["obs"]) ** 2, axis=0))
        assert obs_rms[2] <= 0.02 * env.cfg.target_force_n / env.cfg.force_limit_n, (i, obs_rms)
        # the path preview: the same path in float32 (0.4 mm moves, so to about 1e-4 dz_max)
        preview = slice(-(PATH_PREVIEW_STEPS + 1), None)
        np.testing.assert_allclose(np.asarray(trace["obs"][i])[:, preview],
                                   ref["obs"][:, preview], atol=5e-4)
        if workpiece == "curved":
            assert np.ptp(ref["obs"][:, preview]) > 0.2  # it rises, then falls past the crest
        assert np.mean(ref["normal_force_n"] > 1.0) > 0.9  # the comparison is made in contact


def test_stiffness_per_environment_in_one_batch(batched_rollouts):
    """One compiled batch, three stiffnesses: each env's force/indentation is its own N/m."""
    env, rollout = batched_rollouts["planar"]
    stiffness = [300.0, 3000.0, 30000.0]
    nominal = env.cell.consts.nominal_press_m
    episodes = [EpisodeParams(5.0 / k - nominal, k, 0.3, 10.0, np.zeros(6)) for k in stiffness]
    trace = rollout(stack_params(episodes), jnp.zeros((BATCH, 200)),
                    jax.random.split(jax.random.PRNGKey(1), BATCH))
    for i, k in enumerate(stiffness):
        force = np.asarray(trace["normal_force_n"][i, 50:])
        indentation = SURFACE_Z_M - np.asarray(trace["tcp_pos_m"][i, 50:, 2])
        assert abs(force.mean() / indentation.mean() / k - 1.0) <= CALIBRATION_TOLERANCE


def test_safety_limit_terminates_with_finite_outputs(batched_rollouts):
    env, rollout = batched_rollouts["planar"]
    episodes = [EpisodeParams(0.01, 4000.0, 0.3, 10.0, np.zeros(6))] * BATCH
    actions = np.ones((BATCH, 200))  # keep pressing: 0.5 mm per step into a 4000 N/m part
    trace = rollout(stack_params(episodes), jnp.asarray(actions, jnp.float32),
                    jax.random.split(jax.random.PRNGKey(2), BATCH))
    done = np.asarray(trace["done"][0])
    first = int(np.argmax(done))
    assert done.any() and np.asarray(trace["normal_force_n"][0, first]) > env.cfg.safety_force_n
    expected_penalty = -env.cfg.max_step_penalty * (env.cfg.episode_steps - first - 1)
    assert float(trace["reward"][0, first]) <= expected_penalty
    assert np.all(np.isfinite(np.asarray(trace["reward"]))) and np.all(
        np.isfinite(np.asarray(trace["obs"])))


def test_every_reset_draws_a_new_episode(wrapped_mixed):
    _, wrapped, reset, step = wrapped_mixed
    state = reset(jax.random.split(jax.random.PRNGKey(4), WRAPPED_BATCH))
    seen = [np.asarray(state.info["control"].params.stiffness_n_per_m)]
    for _ in range(3):  # the third step ends the first episode and resets
        state = step(state, jnp.zeros((WRAPPED_BATCH, 1)))
    seen.append(np.asarray(state.info["control"].params.stiffness_n_per_m))
    assert np.all(np.asarray(state.info["control"].step) == 0)
    assert np.all(seen[0] != seen[1]), seen  # a new draw, not brax's cached first state
    for _ in range(3):
        state = step(state, jnp.zeros((WRAPPED_BATCH, 1)))
    third = np.asarray(state.info["control"].params.offset_m)
    assert np.all(np.isfinite(third))


def test_non_finite_state_never_reaches_the_learner(wrapped_mixed):
    _, wrapped, reset, step = wrapped_mixed
    state = reset(jax.random.split(jax.random.PRNGKey(5), WRAPPED_BATCH))
    bad = state.pipeline_state.replace(qvel=state.pipeline_state.qvel.at[0, 0].set(jnp.nan))
    state = step(state.replace(pipeline_state=bad), jnp.zeros((WRAPPED_BATCH, 1)))
    assert float(state.done[0]) == 1.0 and np.all(np.asarray(state.done[1:]) == 0.0)
    assert all(np.all(np.isfinite(np.asarray(o))) for o in state.obs.values())  # both readers'
    assert np.all(np.isfinite(np.asarray(state.reward)))
    assert np.all(np.isfinite(np.asarray(state.pipeline_state.qvel)))  # reset after the fault


def test_reset_randomises_within_stated_ranges(batched_rollouts):
    env, _ = batched_rollouts["planar"]
    cfg = env.cfg
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(6), 256))
    p = states.info["control"].params
    offset, k, mu = (np.asarray(x) for x in (p.offset_m, p.stiffness_n_per_m, p.friction))
    assert np.all(np.abs(offset) <= cfg.initial_offset_range_m)
    assert offset.min() < -0.8 * cfg.initial_offset_range_m and offset.max() > 0.8 * cfg.initial_offset_range_m
    lo, hi = cfg.stiffness_range_n_per_m
    assert np.all((k >= lo * 0.999) & (k <= hi * 1.001))
    # log-uniform: the median is the geometric mean of the bounds
    assert abs(np.log(np.median(k)) - 0.5 * (np.log(lo) + np.log(hi))) < 0.15
    assert np.all((mu >= cfg.friction_range[0]) & (mu <= cfg.friction_range[1]))
    assert len(np.unique(offset)) == 256
    assert states.obs.shape == (256, cfg.observation_size)
    assert np.all(np.abs(np.asarray(states.obs)) <= 1.0)


@pytest.mark.slow
def test_reset_draws_the_sensors_delay_and_drift_in_jax():
    """The jitted reset of the adaptive setup: delays over 0-2 periods, drift within its
    range, stiffness over 300-30,000 N/m, every start re-taught below the safety limit."""
    from grind_mjx.training import presets
    from grind_mjx.twin.cell import Cell
    from grind_mjx.mjx.env import GrindEnv

    env_cfg, _ = presets.get("adaptive").configs()
    env = GrindEnv(Cell.build("planar", env_cfg))
    p = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(7), 128)).info[
        "control"].params
    delays, drift = np.asarray(p.sensor_delay_steps), np.asarray(p.sensor_drift)
    assert set(delays.tolist()) == {0, 1, 2}
    assert np.all(np.abs(drift[:, :3]) <= env_cfg.sensor_drift_range_n_per_s * 1.0001)
    assert np.std(drift[:, 2]) > 0.3 * env_cfg.sensor_drift_range_n_per_s
    k = np.asarray(p.stiffness_n_per_m)
    assert k.min() < 600 and k.max() > 15000
    # re-taught: the start's indentation F_target / k + the offset scaled by k_nominal / k
    # presses at most F_target + 10 mm x 2,000 N/m on any part
    press = env.cell.consts.nominal_press_m + np.asarray(p.offset_m)
    assert np.all(press * k <= env_cfg.target_force_n + 0.0101 * 2000.0)


@pytest.mark.slow
def test_training_and_evaluation_share_one_trace_of_the_period(quiet_cells):
    """The environment's control period is traced once per process: the evaluation rollout
    reuses the trace that a training-like program (brax's unroll: pmap over axis "i", a scan
    of `vmap(env.step)` from reset states) made. Both are only lowered here."""
    from grind_mjx.mjx import batching
    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_closed_loop_rollout
    from grind_mjx.control.streams import episode_set

    env = GrindEnv(quiet_cells["planar"])
    traces = []

    def counted(*args):
        traces.append(1)
        return env._period_impl(*args)

    env._period = jax.jit(counted)
    axis = batching.PMAP_AXIS_NAME
    keys = jax.random.split(jax.random.PRNGKey(0), 2).reshape(1, 2, 2)
    # the reset states' shapes only: nothing here is compiled
    states = jax.eval_shape(jax.vmap(jax.vmap(env.reset)), keys)

    def unroll(state):
        step = lambda s, _: (jax.vmap(env.step)(s, jnp.zeros((2, 1))), None)  # noqa: E731
        return jax.lax.scan(step, state, None, length=2)[0]

    jax.pmap(unroll, axis_name=axis).lower(states)
    assert len(traces) == 1
    rollout = make_closed_loop_rollout(env, lambda obs, memory, choice, shared: (
        jnp.zeros(1), memory), steps=2)
    params = stack_params(episode_set(env.cell, 2, "evaluation", 0))
    rollout.lower(params, np.asarray(jax.random.split(jax.random.PRNGKey(1), 2)),
                  np.zeros(2, np.int32), None)
    assert len(traces) == 1, "the evaluation rollout traced the period again"
