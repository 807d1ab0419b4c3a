"""The twin's float path for the surface (`ScalarSurface`) against the batched `surfaces` code:
the same contact points, and the same force traces, on every part family."""

import numpy as np
import pytest

from grind_mjx.control import classical
from grind_mjx.control.streams import episode_set
from grind_mjx.evaluation import baselines
from grind_mjx.task import surfaces
from grind_mjx.task.scalar_surface import ScalarSurface
from grind_mjx.twin.twin import Twin

PARTS = ("planar", "curved", "procedural", "heightmap")


@pytest.mark.parametrize("part", PARTS)
def test_contact_points_match_the_batched_code(quiet_cells, part):
    cell = quiet_cells[part]
    rng = np.random.default_rng(7)
    for params in episode_set(cell, 3, "evaluation", 0):
        surface = ScalarSurface(cell.consts.bank, params.part, params.relief)
        # over the part and past its edges (where the surface continues flat)
        centres = np.asarray(surfaces.PART_CENTRE_XY_M) + rng.uniform(-0.12, 0.12, (40, 2))
        lifts = rng.uniform(0.004, 0.03, 40)
        point, normal = surfaces.contact_point(cell.consts.bank, params.part, params.relief,
                                               centres, lifts, np)
        for i in range(len(lifts)):
            p, n = surface.contact_point(*centres[i], lifts[i])
            np.testing.assert_allclose(p, point[i], rtol=0, atol=1e-12)
            np.testing.assert_allclose(n, normal[i], rtol=0, atol=1e-12)
        if part == "procedural":  # the relief really is sampled, not skipped
            assert np.any(params.relief[:, 0] != 0.0)


@pytest.mark.parametrize("part", ("curved", "procedural", "heightmap"))
def test_twin_traces_are_the_same_either_way(quiet_cells, part):
    cell = quiet_cells[part]
    params = episode_set(cell, 1, "evaluation", 0)[0]
    pi = lambda o, m: classical.pi_act(o, m, cell.cfg, classical.PIGains(), np)  # noqa: E731
    traces = [Twin(cell, scalar_surface=flag).rollout(params, baselines.stateful(pi, params))
              for flag in (False, True)]
    assert len(traces[0]["normal_force_n"]) == cell.cfg.episode_steps
    np.testing.assert_allclose(traces[1]["normal_force_n"], traces[0]["normal_force_n"],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(traces[1]["tcp_pos_m"], traces[0]["tcp_pos_m"], rtol=0,
                               atol=1e-12)
    assert np.ptp(traces[0]["normal_force_n"]) > 1.0  # the traces press and vary
