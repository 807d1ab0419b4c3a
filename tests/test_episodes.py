"""Named episode streams: seeded, disjoint, and a smaller set is a prefix of a larger one."""

import numpy as np
import pytest

from grind_mjx.config import CellConfig
from grind_mjx.episodes import STREAM_IDS, episode_set


def _key(p):
    return (float(p.offset_m), float(p.stiffness_n_per_m), float(p.friction))


def test_streams_are_disjoint_and_reproducible():
    cfg = CellConfig()
    sets = {s: [_key(p) for p in episode_set(cfg, 64, s, seed=0)] for s in STREAM_IDS}
    for a in STREAM_IDS:
        assert sets[a] == [_key(p) for p in episode_set(cfg, 64, a, seed=0)]  # same seed, same set
        for b in STREAM_IDS:
            if a < b:
                assert not set(sets[a]) & set(sets[b]), (a, b)
    assert not set(sets["summary"]) & {_key(p) for p in episode_set(cfg, 64, "summary", 1)}


def test_a_smaller_set_is_a_prefix_and_draws_vary():
    cfg = CellConfig()
    big, small = episode_set(cfg, 32, "validation", 3), episode_set(cfg, 8, "validation", 3)
    assert [_key(p) for p in small] == [_key(p) for p in big[:8]]
    offsets = np.array([float(p.offset_m) for p in big])
    assert len(np.unique(offsets)) == 32 and np.all(np.abs(offsets) <= cfg.initial_offset_range_m)


@pytest.mark.parametrize("stream, seed, message", [("test", 0, "episode stream must be one of"),
                                                   ("summary", -1, "seed must be")])
def test_bad_stream_or_seed(stream, seed, message):
    with pytest.raises(ValueError, match=message):
        episode_set(CellConfig(), 4, stream, seed)
