"""The stiffness-scheduled PI: its band lookup, the gains it is told per episode, and its tuning
(numpy only; its MJX twin runs in every evaluate.py test through the combined controller)."""

import numpy as np
import pytest

from conftest import QUIET
from grind_mjx.evaluation import baselines
from grind_mjx.control import classical, streams
from grind_mjx.twin.batch_twin import BatchTwin
from grind_mjx.twin.cell import Cell
from grind_mjx.control.classical import GainSchedule, PIGains

SCHEDULE = GainSchedule((1000.0, 10000.0), (PIGains(0.0, 0.8), PIGains(0.1, 0.4),
                                             PIGains(0.0, 0.05)))


def test_bands_hold_their_lower_edge_and_are_open_at_the_ends():
    k = np.array([10.0, 999.0, 1000.0, 9999.0, 10000.0, 1e6])
    np.testing.assert_array_equal(SCHEDULE.band(k, np), [0, 0, 1, 1, 2, 2])
    kp, ki = SCHEDULE.lookup(k, np)
    np.testing.assert_array_equal(ki, [0.8, 0.8, 0.4, 0.4, 0.05, 0.05])
    memory = classical.initial_memory(k, SCHEDULE, np)
    assert memory.shape == (6, classical.MEMORY_SIZE)
    np.testing.assert_array_equal(memory[:, 0], 0.0)
    assert GainSchedule.from_jsonable(SCHEDULE.to_jsonable()) == SCHEDULE


@pytest.mark.parametrize("bad", [dict(edges_n_per_m=(1.0,), gains=(PIGains(),)),
                                 dict(edges_n_per_m=(5.0, 1.0), gains=(PIGains(),) * 3)])
def test_a_malformed_schedule_is_refused(bad):
    with pytest.raises(ValueError, match="GainSchedule"):
        GainSchedule(**bad)


def test_each_episode_runs_with_its_own_bands_gains():
    """Two stiffnesses in one batch: each episode's trace is that of the fixed PI with the
    gains of its band, bit for bit."""
    cell = Cell.build("planar", **QUIET)
    cfg = cell.cfg
    params = [p._replace(stiffness_n_per_m=k) for p, k in
              zip(streams.episode_set(cell, 2, "tuning", 0), (600.0, 20000.0))]
    memory = classical.initial_memory(np.array([600.0, 20000.0]), SCHEDULE, np)
    scheduled = BatchTwin(cell, 2).run(
        lambda o, m: classical.scheduled_pi_act(o, m, cfg, np), params, memory)
    for i, gains in enumerate((PIGains(0.0, 0.8), PIGains(0.0, 0.05))):
        fixed = BatchTwin(cell, 1).run(
            lambda o, m, g=gains: classical.pi_act(o, m, cfg, g, np), params[i:i + 1])
        np.testing.assert_array_equal(scheduled["action"][i], fixed["action"][0])


def test_tuning_finds_the_low_gain_a_stiff_part_needs():
    """On 20,000-30,000 N/m a gain that suits the nominal part overshoots every period; the
    grid search picks the low one, on tuning episodes."""
    result = baselines.tune_schedule(edges_n_per_m=(20000.0,),
                                     stiffness_range_n_per_m=(2000.0, 30000.0),
                                     kp_grid=(0.0,), ki_grid=(0.05, 1.0),
                                     workpieces=("planar",), episodes=2)
    low_band, stiff_band = result["bands"]
    assert stiff_band["best"] == PIGains(0.0, 0.05), stiff_band["table"]
    assert stiff_band["table"][(0.0, 1.0)] > 2 * stiff_band["table"][(0.0, 0.05)]
    assert result["schedule"].gains[1] == PIGains(0.0, 0.05)
    assert low_band["low_n_per_m"] == 2000.0 and stiff_band["high_n_per_m"] == 30000.0
