"""A run's checkpoints: orbax's `CheckpointManager`, one checkpoint per evaluation, the best kept
by its validation metric in the checkpoints themselves.

Layout (`<run>/checkpoints/`): one folder per environment step, `000000123456/`, holding the
item `params/` (brax's PPO parameters `(normalizer, policy, value)`, loadable by
`brax.training.agents.ppo.checkpoint.load(<step>/params)`) and orbax's metadata with the step's
metrics (`VALIDATION_METRIC` and the mean force error). orbax writes each checkpoint into a
temporary folder and renames it when complete, so a process killed mid-write leaves no
half-written step behind: `latest_step` and `best_step` only ever name complete checkpoints,
and the temporary folder is removed when the run is resumed.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Optional

import orbax.checkpoint as ocp

from grind_mjx import import_mjx

import_mjx()  # quietly, before brax (which imports MJX) is imported, here in `load` or by a caller

CHECKPOINT_DIR = "checkpoints"
VALIDATION_METRIC = "eval_episode_reward"
"""The metric that ranks checkpoints (higher is better): mean validation episode reward."""
PARAMS_ITEM = "params"


class RunCheckpoints:
    """The checkpoints of one run directory.

    Args:
      run_dir: the run directory (absolute or relative; orbax is given the absolute path).
      create: make `checkpoints/` if missing; False opens an existing run read-and-append.
    """

    def __init__(self, run_dir: str, create: bool = True):
        self.directory = os.path.join(os.path.abspath(run_dir), CHECKPOINT_DIR)
        options = ocp.CheckpointManagerOptions(
            # keep every evaluation: any point of the reward curve can be reloaded
            max_to_keep=None,
            best_fn=lambda m: float(m[VALIDATION_METRIC]), best_mode="max",
            step_format_fixed_length=12, create=create, cleanup_tmp_directories=True,
            enable_async_checkpointing=False)  # a save is complete when save() returns
        self.manager = ocp.CheckpointManager(self.directory, options=options,
                                             item_names=(PARAMS_ITEM,))

    def save(self, step: int, params: Any, metrics: Dict[str, float]) -> bool:
        """Writes `params` at `step` with its metrics; a step already on disk (the first
        evaluation after a resume) is left as it is. Returns whether it wrote."""
        if step in self.manager.all_steps():
            return False
        self.manager.save(int(step), args=ocp.args.Composite(
            **{PARAMS_ITEM: ocp.args.PyTreeSave(params)}),
            metrics={k: float(v) for k, v in metrics.items()})
        self.manager.wait_until_finished()
        return True

    def latest_step(self) -> Optional[int]:
        """The newest complete checkpoint's step, or None."""
        return self.manager.latest_step()

    def best_step(self) -> Optional[int]:
        """The complete checkpoint with the highest `VALIDATION_METRIC`, or None."""
        return self.manager.best_step()

    def metrics(self, step: int) -> Dict[str, float]:
        return dict(self.manager.metrics(step) or {})

    def params_path(self, step: int) -> str:
        """The folder of a step's brax parameters."""
        return os.path.join(self.directory, f"{int(step):012d}", PARAMS_ITEM)

    def load(self, step: int):
        """brax's `(normalizer, policy, value)` parameters of a step (numpy arrays), read by
        brax's own PPO checkpoint loader."""
        from absl import logging as absl_logging
        from brax.training.agents.ppo import checkpoint as ppo_checkpoint

        # brax's loader asks orbax for step metadata, which lives one folder up (the manager's);
        # orbax then logs a harmless "Metadata file does not exist" warning: keep it quiet.
        verbosity = absl_logging.get_verbosity()
        absl_logging.set_verbosity(absl_logging.ERROR)
        try:
            return ppo_checkpoint.load(self.params_path(step))
        finally:
            absl_logging.set_verbosity(verbosity)

    def close(self) -> None:
        self.manager.close()
