"""Named, disjoint streams of seeded episodes: the one place where episode seeds are made.

Every set of fixed episodes in the project comes from here, so no controller is tuned, a
checkpoint picked, or a result reported on episodes that another stage also used:

  ========== ==================================================================
  stream     used by
  ========== ==================================================================
  tuning     the PI grid searches (`evaluation.baselines.tune_pi`, `tune_schedule`)
  validation the evaluations during training, which pick the exported checkpoint
  summary    the held-out comparison of `summary.json` at the end of a run
  evaluation `evaluate.py`'s twin/MJX scenarios and its export check
  sweep      `evaluate.py`'s stiffness sweep (re-taught per stiffness, `at_stiffnesses`)
  user       `grind_mjx.api.sample_params` / `rollout_dz` defaults
  ========== ==================================================================

A set is named by (stream, seed): `numpy.random.SeedSequence([seed, stream id])` seeds one
generator, whose first `count` draws are the set, so a smaller set is a prefix of a larger one
and two streams never share a generator. Training episodes are drawn inside the jitted reset
from JAX keys (`GrindEnv.reset`), a different generator again. No JAX here.
"""

from __future__ import annotations

import dataclasses
from typing import List, Optional

import numpy as np

from grind_mjx.control import draws
from grind_mjx.control.state import EpisodeParams, as_params

STREAM_IDS = {"tuning": 1, "validation": 2, "summary": 3, "evaluation": 4, "sweep": 5,
              "user": 6}
"""Stream name -> the id mixed into its seed. Ids are fixed forever: reusing one would make
two stages meet the same episodes."""
SENSOR_SUBSTREAM = 1
"""Mixed into a stream's seed (third entry) for the generator of the sensor's delay and drift."""
TOOL_FIXTURE_SUBSTREAM = 2
"""Mixed into a stream's seed (third entry) for the generator of the tool estimate's and the
fixture's errors, drawn only where the config asks for them (every other set is unchanged)."""


def episode_set(cell, count: int, stream: str, seed: int = 0,
                part: Optional[str] = None) -> List[EpisodeParams]:
    """`count` episodes drawn from the cell config's distributions, from one named stream.

    Args:
      cell: the compiled cell (`grind_mjx.twin.cell.Cell`) whose randomisation ranges and
        parts the draws follow.
      count: episodes wanted.
      stream: one of `STREAM_IDS`.
      seed: a non-negative integer; with the stream it names the whole set.
      part: every episode on this part of the cell (default: parts drawn from its mix).
    Returns:
      list of `EpisodeParams` of numpy values (offset m, stiffness N/m, friction, target N,
      (6,) bias, part index, (NUM_RELIEF_TERMS, 4) relief, delay in control periods, (6,)
      drift N/s).
    """
    return _draw(cell, cell.cfg, count, stream, seed, part)


def at_stiffnesses(cell, stiffness_n_per_m, stream: str,
                   seed: int = 0) -> List[EpisodeParams]:
    """One episode per stiffness (N/m) of `stiffness_n_per_m`, drawn from a named stream (a
    prefix of its draws) and re-taught for that stiffness (`draws.reteach_for_stiffness`):
    the stiffness sweep's and the schedule tuning's episodes.

    Each offset is re-taught from the one drawn, so a config that re-teaches its own draws
    (`reteach_per_stiffness`) gives the same episodes here as one that does not.
    """
    stiffness = [float(k) for k in stiffness_n_per_m]
    as_drawn = dataclasses.replace(cell.cfg, reteach_per_stiffness=False)
    out = []
    for p, k in zip(_draw(cell, as_drawn, len(stiffness), stream, seed, None), stiffness):
        p = p._replace(stiffness_n_per_m=k)
        retaught = draws.reteach_for_stiffness(as_params(p, np, np.float64),
                                                 cell.consts, cell.cfg, np)
        out.append(p._replace(offset_m=float(retaught.offset_m)))
    return out


def _draw(cell, cfg, count: int, stream: str, seed: int,
          part: Optional[str]) -> List[EpisodeParams]:
    """`episode_set`'s draws under `cfg` (the cell's config, or a variant of it)."""
    if stream not in STREAM_IDS:
        raise ValueError(f"episode stream must be one of {sorted(STREAM_IDS)}, got {stream!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), STREAM_IDS[stream]]))
    uniforms = rng.random((count, draws.NUM_UNIFORMS))
    # The sensor's delay and drift from a generator of their own (see NUM_SENSOR_UNIFORMS).
    sensor_rng = np.random.default_rng(np.random.SeedSequence([int(seed), STREAM_IDS[stream],
                                                               SENSOR_SUBSTREAM]))
    sensor_uniforms = sensor_rng.random((count, draws.NUM_SENSOR_UNIFORMS))
    index = None if part is None else cell.part_index(part)
    out = [draws.sensor_from_uniforms(
               draws.episode_from_uniforms(u, cfg, cell.consts, np, index), v, cfg, np)
           for u, v in zip(uniforms, sensor_uniforms)]
    if cfg.tool_estimate_randomised or cfg.fixture_randomised:
        cell_rng = np.random.default_rng(np.random.SeedSequence(
            [int(seed), STREAM_IDS[stream], TOOL_FIXTURE_SUBSTREAM]))
        out = [draws.tool_and_fixture_from_uniforms(p, w, cfg, np) for p, w in zip(
            out, cell_rng.random((count, draws.NUM_TOOL_FIXTURE_UNIFORMS)))]
    return out
