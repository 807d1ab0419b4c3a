"""Named episode streams: seeded, disjoint, and a smaller set is a prefix of a larger one."""

import numpy as np
import pytest

import functools

from grind_mjx.twin.cell import Cell
from grind_mjx.control.streams import STREAM_IDS, episode_set


@functools.lru_cache(maxsize=None)
def _cell():
    return Cell.build(parts=("planar", "curved", "procedural"))


def _key(p):
    return (float(p.offset_m), float(p.stiffness_n_per_m), float(p.friction))


def test_streams_are_disjoint_and_reproducible():
    cell = _cell()
    sets = {s: [_key(p) for p in episode_set(cell, 64, s, seed=0)] for s in STREAM_IDS}
    for a in STREAM_IDS:
        assert sets[a] == [_key(p) for p in episode_set(cell, 64, a, seed=0)]  # same seed, same set
        for b in STREAM_IDS:
            if a < b:
                assert not set(sets[a]) & set(sets[b]), (a, b)
    assert not set(sets["summary"]) & {_key(p) for p in episode_set(cell, 64, "summary", 1)}


def test_a_smaller_set_is_a_prefix_and_draws_vary():
    cell = _cell()
    cfg = cell.cfg
    big, small = episode_set(cell, 32, "validation", 3), episode_set(cell, 8, "validation", 3)
    assert [_key(p) for p in small] == [_key(p) for p in big[:8]]
    offsets = np.array([float(p.offset_m) for p in big])
    assert len(np.unique(offsets)) == 32 and np.all(np.abs(offsets) <= cfg.initial_offset_range_m)


def test_the_start_offset_spans_its_range_about_its_centre():
    """Passes that start off the part: the offsets fill [centre - range, centre + range]."""
    cell = Cell.build("planar", initial_offset_centre_m=-0.0075, initial_offset_range_m=0.0025)
    offsets = np.array([float(p.offset_m) for p in episode_set(cell, 64, "validation", 0)])
    assert np.all((offsets >= -0.01) & (offsets <= -0.005))
    assert offsets.min() < -0.0095 and offsets.max() > -0.0055


@pytest.mark.parametrize("stream, seed, message", [("test", 0, "episode stream must be one of"),
                                                   ("summary", -1, "seed must be")])
def test_bad_stream_or_seed(stream, seed, message):
    with pytest.raises(ValueError, match=message):
        episode_set(_cell(), 4, stream, seed)


def test_parts_follow_the_mix_and_a_named_part_is_kept():
    cell = _cell()
    parts = np.array([int(p.part) for p in episode_set(cell, 300, "validation", 0)])
    assert set(parts) == {0, 1, 2} and np.all(np.abs(np.bincount(parts) / 300 - 1 / 3) < 0.08)
    curved = episode_set(cell, 8, "validation", 0, part="curved")
    assert all(int(p.part) == 1 and not np.any(p.relief) for p in curved)
    relief = [p.relief for p in episode_set(cell, 8, "validation", 0, part="procedural")]
    assert all(np.any(r) for r in relief) and not np.allclose(relief[0], relief[1])
    with pytest.raises(ValueError, match="part 'heightmap' is not in this cell"):
        episode_set(cell, 2, "validation", 0, part="heightmap")
