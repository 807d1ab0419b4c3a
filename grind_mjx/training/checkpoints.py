"""A run's checkpoints: orbax's `CheckpointManager`, one checkpoint per evaluation, the best kept
by its validation metric in the checkpoints themselves.

Layout (`<run>/checkpoints/`): one folder per environment step, `000000123456/`, holding the
item `params/` (brax's PPO parameters `(normalizer, policy, value)`, loadable by
`brax.training.agents.ppo.checkpoint.load(<step>/params)`) and orbax's metadata with the step's
metrics (`VALIDATION_METRIC` and the mean force error). orbax writes each checkpoint into a
temporary folder and renames it when complete, so a process killed mid-write leaves no
half-written step behind: `latest_step` and `best_step` only ever name complete checkpoints,
and the temporary folder is removed when the run is resumed.

A run exports the best checkpoint by `ppo.export_metric` (`RunCheckpoints.best_step`): the
validation reward, or, for a run with removal on, the uniformity of the depth its validation
passes left.
"""

from __future__ import annotations

import math
import os
from typing import Any, Dict, List, Optional

import orbax.checkpoint as ocp

from grind_mjx import runtime
from grind_mjx.task.validation import one_of
from grind_mjx.training.run_config import EXPORT_METRICS

runtime.import_mjx()  # quietly, before brax (which imports MJX) is imported in `load`

CHECKPOINT_DIR = "checkpoints"
VALIDATION_METRIC = "eval_episode_reward"
"""The metric orbax ranks checkpoints by (higher is better): mean validation episode reward."""
DEPTH_CV_METRIC = "eval_depth_cv"
"""A removal run's validation depth uniformity (lower is better): the geometric mean over the
workpieces of the centre-line depth's coefficient of variation
(`grind_mjx.training.evaluator.Evaluator.validation`)."""
DEPTH_OFF_TARGET_METRIC = "eval_depth_off_target"
"""A removal run's worst workpiece's |mean depth / h* - 1| on the validation passes."""
DEPTH_OFF_TARGET_LIMIT = 0.2
"""Ranked by depth uniformity, a checkpoint is a candidate only if every workpiece's mean
depth is within this fraction of h*: an even groove at the wrong depth is not the goal."""
PARAMS_ITEM = "params"


def validation_metrics(evaluation: Dict[str, float]) -> Dict[str, float]:
    """What a checkpoint records of its validation (`grind_mjx.training.evaluator.Evaluator.
    validation`), under the names progress.csv gives them too: `VALIDATION_METRIC` and the
    mean force error; with removal on, the figures `ppo.export_metric` can rank by
    (`DEPTH_CV_METRIC`, `DEPTH_OFF_TARGET_METRIC`) and each part's CV, "eval_<part>_depth_cv"."""
    out = {VALIDATION_METRIC: evaluation["episode_reward"],
           "eval_mean_abs_force_error_n": evaluation["mean_abs_err_n"]}
    if "depth_cv" in evaluation:
        out.update({DEPTH_CV_METRIC: evaluation["depth_cv"],
                    DEPTH_OFF_TARGET_METRIC: evaluation["depth_off_target"]})
        out.update({f"eval_{key.split('/')[0]}_depth_cv": value  # each part's
                    for key, value in evaluation.items() if key.endswith("/depth_cv")})
    return out


def _to_host(params):
    """brax's `(normalizer, policy, value)` with host numpy arrays for leaves: in a multi-
    process run orbax refuses to write device-local jax.Arrays. The normaliser's 64-bit step
    count (brax's `UInt64`, which turns its halves back into jax.Arrays) is stored as the
    {"hi", "lo"} dict that brax's own loader turns back into one."""
    import jax
    import numpy as np
    from brax.training import types as brax_types

    normalizer, *rest = params
    count = normalizer.count
    if isinstance(count, brax_types.UInt64):
        normalizer = normalizer.replace(count={"hi": count.hi, "lo": count.lo})
    return jax.tree.map(np.asarray, (normalizer, *rest))


class RunCheckpoints:
    """The checkpoints of one run directory.

    Args:
      run_dir: the run directory (absolute or relative; orbax is given the absolute path).
      create: make `checkpoints/` if missing; False opens an existing run read-and-append.
    """

    def __init__(self, run_dir: str, create: bool = True, solo: bool = False):
        import jax

        self.directory = os.path.join(os.path.abspath(run_dir), CHECKPOINT_DIR)
        # orbax synchronises every save and restore across the processes of a multi-process
        # run; `solo` makes this process the only participant (process 0 writes alone).
        me = jax.process_index()
        processes = (ocp.options.MultiprocessingOptions(primary_host=me, active_processes={me})
                     if solo and jax.process_count() > 1 else ocp.options.MultiprocessingOptions())
        options = ocp.CheckpointManagerOptions(
            # keep every evaluation: any point of the reward curve can be reloaded
            max_to_keep=None,
            best_fn=lambda m: float(m[VALIDATION_METRIC]), best_mode="max",
            step_format_fixed_length=12, create=create, cleanup_tmp_directories=True,
            enable_async_checkpointing=False,  # a save is complete when save() returns
            multiprocessing_options=processes)
        self.manager = ocp.CheckpointManager(
            self.directory, options=options,
            item_handlers={PARAMS_ITEM: ocp.PyTreeCheckpointHandler()})

    def save(self, step: int, params: Any, metrics: Dict[str, float]) -> bool:
        """Writes `params` at `step` with its metrics; a step already on disk (the first
        evaluation after a resume) is left as it is. Returns whether it wrote."""
        if step in self.manager.all_steps():
            return False
        params = _to_host(params)
        self.manager.save(int(step), args=ocp.args.Composite(
            **{PARAMS_ITEM: ocp.args.PyTreeSave(params)}),
            metrics={k: float(v) for k, v in metrics.items()})
        self.manager.wait_until_finished()
        return True

    def steps(self) -> List[int]:
        """Every complete checkpoint's step, oldest first."""
        return sorted(int(step) for step in self.manager.all_steps())

    def latest_step(self) -> Optional[int]:
        """The newest complete checkpoint's step, or None."""
        return self.manager.latest_step()

    def best_step(self, export_metric: str = "episode_reward") -> Optional[int]:
        """The best complete checkpoint by `export_metric` (one of
        `grind_mjx.training.run_config.EXPORT_METRICS`), or None.

        "episode_reward": the highest `VALIDATION_METRIC`. "depth_cv": the lowest
        `DEPTH_CV_METRIC` among the checkpoints whose depth is on target
        (`DEPTH_OFF_TARGET_LIMIT`); the highest reward where none is, or where the
        checkpoints hold no depth figures (a run with removal off).
        """
        one_of("export_metric", export_metric, EXPORT_METRICS)
        if export_metric == "depth_cv":
            scored = [(m[DEPTH_CV_METRIC], step) for step in self.steps()
                      for m in [self.metrics(step)]
                      if math.isfinite(m.get(DEPTH_CV_METRIC, math.nan))
                      and m.get(DEPTH_OFF_TARGET_METRIC, 0.0) <= DEPTH_OFF_TARGET_LIMIT]
            if scored:
                return min(scored)[1]
        return self.manager.best_step()

    def metrics(self, step: int) -> Dict[str, float]:
        return dict(self.manager.metrics(step) or {})

    def load(self, step: int):
        """brax's `(normalizer, policy, value)` parameters of a step, as numpy arrays.

        Read through this manager (so a solo process 0 reads without waiting for the others)
        into what brax's own `ppo.checkpoint.load(<step>/params)` returns; a test checks that
        both agree."""
        import jax
        import numpy as np
        from brax.training.acme import running_statistics
        from brax.training import types as brax_types

        tree = self.manager.item_metadata(step)[PARAMS_ITEM]
        restore_args = jax.tree.map(lambda _: ocp.RestoreArgs(restore_type=np.ndarray), tree)
        params = self.manager.restore(step, args=ocp.args.Composite(**{
            PARAMS_ITEM: ocp.args.PyTreeRestore(restore_args=restore_args)}))[PARAMS_ITEM]
        params = list(params)
        stats = dict(params[0])
        if isinstance(stats["count"], dict) and "hi" in stats["count"]:
            stats["count"] = brax_types.UInt64(**stats["count"])
        params[0] = running_statistics.RunningStatisticsState(**stats)
        return params

    def close(self) -> None:
        self.manager.close()
