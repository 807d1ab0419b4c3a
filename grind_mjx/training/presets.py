"""Named training setups: `python train.py --preset NAME`, then any --env.*/--ppo.* flag on top.

A preset is a documented set of config values that replaces the defaults; flags given beside
it override it field by field. The run's config.json records the resolved config, so a run
never depends on a preset's later changes (and a resume takes no --preset).
"""

from __future__ import annotations

import dataclasses
from typing import Dict, Mapping

from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.training.run_config import PPOConfig


@dataclasses.dataclass(frozen=True)
class Preset:
    """A named setup: what it is for, and the config fields it sets (dotted names)."""

    summary: str
    env: Mapping[str, object] = dataclasses.field(default_factory=dict)
    ppo: Mapping[str, object] = dataclasses.field(default_factory=dict)

    def configs(self):
        """(CellConfig, PPOConfig) with this preset's values over the defaults."""
        return with_overrides(CellConfig(), dict(self.env)), dataclasses.replace(
            PPOConfig(), **dict(self.ppo))


PRESETS: Dict[str, Preset] = {
    "cpu": Preset(
        "the default: a laptop or workstation CPU (docs/results.md)"),
    "gpu": Preset(
        "one GPU: 4,096 environments and a larger batch per update (not yet measured on a GPU; "
        "docs/scaling.md)",
        ppo={"num_envs": 4096, "batch_size": 256, "num_minibatches": 16, "unroll_length": 20,
             "num_updates_per_batch": 4, "num_timesteps": 4_000_000, "num_evals": 10,
             "num_eval_envs": 128}),
    "paper": Preset(
        "the paper's state: the 6 normalised wrench components, no history (docs/design.md)",
        env={"observation_mode": "paper", "path_preview_steps": 0}),
    "adaptive": Preset(
        "one controller for parts of 300-30,000 N/m (log-uniform), the built-in and random "
        "parts, each episode re-taught for its stiffness, a sensor with 0-2 periods of delay "
        "and a drifting bias, a preview of the taught path, a critic told the stiffness, "
        "delay and true force, and a penalty on jerky dz; about half an hour on 2 CPU cores, "
        "more --ppo.num_envs on a GPU (docs/results.md)",
        # Each choice below was measured against its alternatives (docs/experiments.md):
        # 8 periods of history, the path's z over the last and next 2 periods, the
        # action-rate term at 0.3, the entropy bonus and the privileged critic.
        env={"stiffness_range_n_per_m": (300.0, 30000.0), "reteach_per_stiffness": True,
             "sensor_delay_range_steps": (0, 2), "sensor_drift_range_n_per_s": 0.05,
             "history_length": 8, "path_preview_steps": 2,
             "reward_scales": (("force_error", 1.0), ("termination", 1.0),
                               ("action_rate", 0.3))},
        ppo={"workpieces": ("planar", "curved", "procedural"), "num_timesteps": 4_096_000,
             "num_evals": 21, "num_eval_envs": 96, "summary_episodes": 64,
             "entropy_cost": 1e-3, "privileged_critic": True}),
    "removal": Preset(
        "grinding to depth: removal on, a feed that ramps up from rest and down to it, passes "
        "that start off the part and land by a guarded approach, and the force aimed at the "
        "depth removal.target_depth_um (0: the target force's on flat stock) given the feed and "
        "the part's shape; the reward adds the depth the pass leaves and, weighted 2, any "
        "overcut; the observation adds the feed speed, the part's normal under the head and "
        "the force along it, the path preview, the force for the depth over 4 periods and the "
        "force's error to it; 12 evaluations, the export the checkpoint whose validation "
        "passes left the most even depth (docs/removal.md)",
        env={"removal.enabled": True, "removal.schedule_force": True,
             "feed_acceleration_m_per_s2": 0.1, "reteach_per_stiffness": True,
             "initial_offset_centre_m": -0.0075, "initial_offset_range_m": 0.0025,
             "approach_speed_m_per_s": 0.025,
             "observe_feed_speed": True, "observe_part_normal": True,
             "observe_depth_force_error": True, "history_length": 4,
             "path_preview_steps": 4,
             "reward_scales": (("force_error", 1.0), ("termination", 1.0),
                               ("depth_error", 1.0), ("overcut", 2.0))},
        # The validation passes' depth CV ranks the checkpoints as the sweep's episodes do,
        # the validation reward does not (docs/removal.md).
        ppo={"workpieces": ("planar", "curved", "procedural"), "num_timesteps": 1_843_200,
             "num_evals": 12, "num_eval_envs": 96, "export_metric": "depth_cv"}),
    "follow": Preset(
        "the tool along the part's normal, as a CAM path holds it: the curved part and the "
        "steep ridge, the compensation's tool mass off by up to 5 g and its centre of mass by "
        "up to 3 mm, and the part in its fixture up to 1 degree and 2 mm off its taught pose "
        "(docs/own-part.md); with --ppo.workpieces mesh and --env.mesh.* a CAD part",
        env={"tool_axis": "normal", "tool_mass_error_range_kg": (-0.005, 0.005),
             "tool_com_error_m": 0.003, "fixture_tilt_range_deg": 1.0,
             "fixture_shift_range_m": 0.002},
        ppo={"workpieces": ("curved", "ridge")}),
    "smoke": Preset(
        "a few minutes on the default's planar and curved parts that checks an install end to "
        "end (the test suite's run; it learns, but not to the quality bar)",
        ppo={"workpieces": ("planar", "curved"), "num_timesteps": 81_920, "num_envs": 64,
             "batch_size": 32, "num_minibatches": 8, "unroll_length": 10,
             "num_updates_per_batch": 4, "num_evals": 4, "num_eval_envs": 8,
             "summary_episodes": 8}),
}
"""The presets `--preset` accepts, by name."""


def describe() -> str:
    """One line per preset, for --help."""
    return "\n".join(f"  {name}: {p.summary}" for name, p in PRESETS.items())


def get(name: str | None) -> Preset:
    """The preset called `name`; raises ValueError naming the ones there are."""
    if name not in PRESETS:
        got = "no value" if name is None else repr(name)
        raise ValueError(f"--preset must be one of {sorted(PRESETS)}, got {got}")
    return PRESETS[name]
