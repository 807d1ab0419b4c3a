"""The guarded approach (`approach_speed_m_per_s`): a pass that starts off the part presses into
it at the approach's speed, whatever the controller asks, until the head first presses with a
tenth of the target force; then the controller acts. Twin only (MJX runs the same code, and
`tests/test_removal.py` holds the two engines to each other with it on)."""

import math

import numpy as np
import pytest

from grind_mjx.control import EpisodeParams, classical
from grind_mjx.evaluation import baselines
from grind_mjx.task.config import APPROACH_CONTACT_FRACTION, CellConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.twin.cell import Cell
from grind_mjx.twin.twin import Twin

from conftest import QUIET

START_ABOVE_M = 0.004
"""How far above touching the part the passes start (m)."""
APPROACH_M_PER_S = 0.0125
"""Half the fastest approach at the default dz_max and control period."""


@pytest.fixture(scope="module")
def cells():
    """Planar cells, noise-free, with the approach off and on."""
    return {speed: Cell.build("planar", **QUIET, approach_speed_m_per_s=speed)
            for speed in (0.0, APPROACH_M_PER_S)}


def above_the_part(cell, stiffness_n_per_m=2000.0):
    """Episode parameters whose head starts START_ABOVE_M above touching the part."""
    press = cell.cfg.target_force_n / cell.cfg.stiffness_nominal_n_per_m  # the taught press
    return EpisodeParams(-(press + START_ABOVE_M), stiffness_n_per_m, 0.3,
                         cell.cfg.target_force_n, np.zeros(6))


def test_the_approach_lands_a_pass_that_starts_off_the_part(cells):
    off, on = cells[0.0], cells[APPROACH_M_PER_S]
    hold = np.zeros(on.cfg.episode_steps)  # a controller that never moves the press
    without = Twin(off).rollout(above_the_part(off), hold)
    assert np.max(without["normal_force_n"]) < 0.05  # it never reaches the part
    trace = Twin(on).rollout(above_the_part(on), hold)
    force, action = trace["normal_force_n"], np.asarray(trace["action"])
    threshold = APPROACH_CONTACT_FRACTION * on.cfg.target_force_n
    landed = int(np.argmax(force >= threshold))
    per_period = APPROACH_M_PER_S * on.cfg.control_period_s
    earliest = math.floor(START_ABOVE_M / per_period) - 2  # the servos lag a period or two
    assert earliest <= landed <= earliest + 6, landed
    # the approach's press until the period after the first press, the controller's after
    np.testing.assert_allclose(action[:landed + 1], per_period / on.cfg.dz_max_m)
    np.testing.assert_array_equal(action[landed + 1:], 0.0)
    # the approach stopped there: the press the controller holds keeps the head in contact,
    # near the first press's force, not pressing on
    assert 0.5 * threshold < np.min(force[landed + 5:]) <= np.max(force[landed:]) < 3 * threshold


def test_the_batched_twin_approaches_as_the_single_twin(cells):
    """The PI after the approach, in both twins, noise-free: the same applied actions and
    forces, also where the first press comes on a stiffer part a period earlier."""
    cell = cells[APPROACH_M_PER_S]
    params = [above_the_part(cell, k) for k in (1000.0, 2000.0, 4000.0)]
    pi = lambda obs, mem: classical.pi_act(obs, mem, cell.cfg, classical.PIGains(), np)
    batch = baselines.run_episode_traces(cell, pi, params)
    per_period = APPROACH_M_PER_S * cell.cfg.control_period_s / cell.cfg.dz_max_m
    for i, p in enumerate(params):
        single = Twin(cell).rollout(p, baselines.stateful(pi, p))
        np.testing.assert_allclose(batch["action"][i], single["action"], atol=1e-9)
        np.testing.assert_allclose(batch["normal_force_n"][i], single["normal_force_n"],
                                   atol=1e-6)
        assert batch["action"][i][0] == pytest.approx(per_period)  # the approach's press
        assert np.any(batch["action"][i] != per_period)  # and then the PI's


def test_the_approach_is_off_by_default():
    assert CellConfig().approach_speed_m_per_s == 0.0


@pytest.mark.parametrize("value,words", [(-0.001, ">= 0"), (0.03, "[0, 0.025]")])
def test_bad_approach_speed_names_the_field_and_its_range(value, words):
    with pytest.raises(ValueError, match="approach_speed_m_per_s") as err:
        with_overrides(CellConfig(), {"approach_speed_m_per_s": value}).validate()
    assert words in str(err.value)
