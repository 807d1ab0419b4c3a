"""The batched twin (`mujoco.batch` + the control over the batch in numpy) against the single
twin: the same episode gives the same trace, bit for bit, whichever episodes share its batch."""

import numpy as np
import pytest

from grind_mjx.evaluation import baselines
from grind_mjx.control import classical, streams
from grind_mjx.twin.batch_twin import BatchTwin
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin


def _pi(cfg):
    return lambda o, m: classical.pi_act(o, m, cfg, classical.PIGains(), np)


def _single(cell, act, params, seed=0):
    """(E, T) normal force of each episode in its own single twin (NaN after a termination),
    sampling the part with the batched surface code that BatchTwin runs (the single twin's
    float path agrees to rounding: tests/test_scalar_surface.py)."""
    out = np.full((len(params), cell.cfg.episode_steps), np.nan)
    for i, p in enumerate(params):
        twin = Twin(cell, seed=seed, scalar_surface=False)
        force = twin.rollout(p, baselines.stateful(act, p))["normal_force_n"]
        out[i, :len(force)] = force
    return out


def test_a_mixed_batch_equals_single_twins_bit_for_bit(quiet_cells):
    """Every kind of part in one batch, PI control, noise off; one episode pressed into the
    safety limit ends early (NaN after it) while the others run on unchanged."""
    cell = quiet_cells["mixed"]
    params = [streams.episode_set(cell, 1, "evaluation", 3, part=name)[0]
              for name in cell.part_names]
    stiff = params[0]._replace(stiffness_n_per_m=30_000.0)
    params = params + [stiff]
    pi = _pi(cell.cfg)

    def act(obs, memory):  # PI everywhere, full press in the stiff episode
        action, memory = pi(obs, memory)
        return np.where(np.arange(len(obs))[:, None] == len(obs) - 1, 1.0, action), memory

    got = BatchTwin(cell, nsim=8).run(act, params)["normal_force_n"]
    want = _single(cell, pi, params[:-1])
    np.testing.assert_array_equal(got[:-1], want)
    ended = np.isnan(got[-1])
    assert ended.any() and not ended[0], "the stiff episode must end early, after its start"
    assert np.nanmax(np.abs(got[-1])) > cell.cfg.safety_force_n
    assert np.nanmean(np.abs(want[:, 25:] - 10.0)) < 1.0  # PI holds the force: a real run


def test_noise_and_chunks_follow_the_seed():
    """With sensor noise on, a batch of one is the single twin of the same seed, bit for bit;
    episodes beyond `nsim` run in further chunks."""
    cell = Cell.build("curved")
    params = streams.episode_set(cell, 3, "evaluation", 0)
    pi = _pi(cell.cfg)
    one = BatchTwin(cell, nsim=1, seed=5).run(pi, params[:1])["normal_force_n"]
    np.testing.assert_array_equal(one, _single(cell, pi, params[:1], seed=5))
    chunked = BatchTwin(cell, nsim=2, seed=5).run(pi, params)["normal_force_n"]
    assert chunked.shape == (3, cell.cfg.episode_steps) and np.isfinite(chunked).all()
    again = BatchTwin(cell, nsim=2, seed=5).run(pi, params)["normal_force_n"]
    np.testing.assert_array_equal(chunked, again)
    other = BatchTwin(cell, nsim=2, seed=6).run(pi, params)["normal_force_n"]
    assert not np.array_equal(chunked, other)


def test_too_many_episodes_for_one_reset():
    cell = Cell.build("planar")
    with pytest.raises(ValueError, match="1 to 2 episodes"):
        BatchTwin(cell, nsim=2).reset(streams.episode_set(cell, 3, "evaluation", 0))
