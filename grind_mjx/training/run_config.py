"""Typed config of a training run: Brax PPO's hyper-parameters and the run around them."""

from __future__ import annotations

import dataclasses
from typing import Tuple

from grind_mjx.task.config import WORKPIECES, CellConfig
from grind_mjx.task.validation import (boolean, finite, non_negative, one_of, part_weights,
                                       positive, positive_integer)

LR_SCHEDULES = ("none", "adaptive_kl")
"""The step-size schedules of brax's PPO (`brax.training.agents.ppo.optimizer.LRSchedule`)."""
EXPORT_METRICS = ("episode_reward", "depth_cv")
"""`ppo.export_metric`'s values (`grind_mjx.training.checkpoints.RunCheckpoints.best_step`)."""


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Brax PPO (`brax.training.agents.ppo.train`) and the run around it.

    The defaults are the default run on a CPU (docs/results.md): many gradient steps per
    sample, because on a few CPU cores environment steps are the scarce resource.
    """

    workpieces: Tuple[str, ...] = ("planar", "curved")
    """Workpieces trained on together, from planar, curved, ridge (a steep ridge), heightmap
    (env.heightmap), mesh (a CAD part, env.mesh) and procedural (a new random part every
    episode, env.procedural). Every reset draws its part, so every batch mixes them; one
    compiled step serves them all."""
    part_weights: Tuple[float, ...] = ()
    """Share of each workpiece in the training episodes, one per entry of `workpieces`
    (normalised); empty = equal shares."""
    num_timesteps: int = 860_160
    """Environment (control) steps of training: 84 updates of the default batch shape."""
    num_envs: int = 64
    """Parallel environments (divisible by the device count). 64 on a CPU: MJX's throughput
    there is almost flat in the batch size, and a small batch updates the policy more often
    per sample (docs/design.md)."""
    unroll_length: int = 20
    """Steps per environment per rollout segment; the PPO loss is computed over these."""
    batch_size: int = 32
    """Segments per minibatch."""
    num_minibatches: int = 16
    """Minibatches per update; batch_size x num_minibatches segments are collected per step."""
    num_updates_per_batch: int = 8
    """Passes over each collected batch."""
    learning_rate: float = 3e-4
    """Adam step size (the start value under the adaptive_kl schedule)."""
    learning_rate_schedule: str = "none"
    """Brax PPO's step-size schedule: "none" (constant) or "adaptive_kl" (divide the step size
    by 1.5 when an update's KL divergence exceeds 2 x desired_kl, multiply by 1.5 below half
    of it, within 1e-5..1e-2). A resumed run restarts it at learning_rate."""
    desired_kl: float = 0.01
    """KL divergence per update that the adaptive_kl schedule aims at."""
    entropy_cost: float = 0.0
    """Weight of the entropy bonus (0: the policy's own scale still explores; docs/experiments.md
    has the measured alternatives)."""
    discounting: float = 0.97
    """Discount per 20 ms step (horizon ~0.7 s: force errors are corrected within tenths of a s)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clipping_epsilon: float = 0.2
    """PPO ratio clipping."""
    max_grad_norm: float = 1.0
    """Gradient-norm clipping."""
    reward_scaling: float = 1.0
    """Multiplier on rewards inside PPO."""
    normalize_observations: bool = True
    """Running mean/std normalisation of observations. On: the wrench components differ by
    two orders of magnitude (torques are ~1 % of T_max), which slows learning when raw."""
    policy_hidden_sizes: Tuple[int, ...] = (256, 128, 128, 128)
    """Actor hidden layers (ReLU), the paper's."""
    value_hidden_sizes: Tuple[int, ...] = (256, 128, 128, 128)
    """Critic hidden layers (ReLU)."""
    privileged_critic: bool = False
    """Asymmetric actor-critic: the critic (only) is also told the episode's stiffness and
    sensor delay and the true, noise-free force (`grind_mjx.control.PRIVILEGED_LAYOUT`). The policy and
    its export are unchanged: they read what a real cell measures."""
    num_evals: int = 4
    """Evaluations (and checkpoints) over the run, the first before training."""
    num_eval_envs: int = 64
    """Episodes per evaluation (split between the workpieces)."""
    export_metric: str = "episode_reward"
    """Which checkpoint the run exports: "episode_reward", the highest mean validation
    episode reward; or, with env.removal.enabled, "depth_cv", the most even depth on the
    validation passes (the lowest geometric mean over the workpieces of the centre-line
    depth's CV) among those whose mean depth is within 20 % of h* on every workpiece
    (`grind_mjx.training.checkpoints.RunCheckpoints.best_step`)."""
    seed: int = 0
    """Seed of everything random in the run."""
    summary_episodes: int = 32
    """Held-out randomised episodes per workpiece in summary.json."""
    settle_s: float = 0.5
    """Time excluded at the start of each episode from the error metrics (s)."""
    band_n: float = 0.2
    """Half width of the force band of the quality bar (N)."""

    def validate(self, device_count: int = 1) -> "PPOConfig":
        """Raises ValueError naming the field and the allowed values."""
        if not self.workpieces or any(w not in WORKPIECES for w in self.workpieces):
            raise ValueError(f"ppo.workpieces must be a non-empty list from {list(WORKPIECES)}, "
                             f"got {list(self.workpieces)}")
        if len(set(self.workpieces)) != len(self.workpieces):
            raise ValueError(f"ppo.workpieces must not repeat, got {list(self.workpieces)}")
        for name in ("num_timesteps", "num_envs", "unroll_length", "batch_size",
                     "num_minibatches", "num_updates_per_batch", "num_evals", "num_eval_envs",
                     "summary_episodes"):
            positive_integer(f"ppo.{name}", getattr(self, name))
        one_of("ppo.learning_rate_schedule", self.learning_rate_schedule, LR_SCHEDULES)
        one_of("ppo.export_metric", self.export_metric, EXPORT_METRICS)
        for name in ("learning_rate", "desired_kl", "clipping_epsilon", "max_grad_norm",
                     "reward_scaling", "band_n"):
            positive(f"ppo.{name}", getattr(self, name))
        for name in ("entropy_cost", "settle_s"):
            non_negative(f"ppo.{name}", getattr(self, name))
        for name in ("discounting", "gae_lambda"):
            value = getattr(self, name)
            finite(f"ppo.{name}", value)
            if not 0 < value <= 1:
                raise ValueError(f"ppo.{name} must be in (0, 1], got {value!r}")
        for name in ("normalize_observations", "privileged_critic"):
            boolean(f"ppo.{name}", getattr(self, name))
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"ppo.seed must be an integer, got {self.seed!r}")
        if self.part_weights:
            part_weights("ppo.part_weights", self.part_weights, self.workpieces)
        if self.num_envs % device_count:
            raise ValueError(f"ppo.num_envs ({self.num_envs}) must be divisible by the device "
                             f"count {device_count}")
        if (self.batch_size * self.num_minibatches) % self.num_envs:
            raise ValueError(f"ppo.batch_size x ppo.num_minibatches ({self.batch_size} x "
                             f"{self.num_minibatches}) must be divisible by ppo.num_envs "
                             f"({self.num_envs})")
        if self.num_eval_envs % len(self.workpieces):
            raise ValueError(f"ppo.num_eval_envs ({self.num_eval_envs}) must be divisible by the "
                             f"number of workpieces ({len(self.workpieces)})")
        for name in ("policy_hidden_sizes", "value_hidden_sizes"):
            sizes = getattr(self, name)
            if not sizes or any(not isinstance(s, int) or s < 1 for s in sizes):
                raise ValueError(f"ppo.{name} must be a non-empty list of positive integers, "
                                 f"got {list(sizes)}")
        return self


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Everything a training run is made from: the cell (env) and PPO."""

    env: CellConfig = CellConfig()
    ppo: PPOConfig = PPOConfig()

    def validate(self, device_count: int = 1) -> "RunConfig":
        """Both configs, the cell's for the parts `ppo.workpieces` names."""
        self.ppo.validate(device_count)
        self.env.validate(parts=self.ppo.workpieces)
        if self.ppo.export_metric == "depth_cv" and not self.env.removal.enabled:
            raise ValueError('ppo.export_metric "depth_cv" needs env.removal.enabled true '
                             '(the depth is measured only with removal on); use '
                             '"episode_reward" or turn removal on')
        return self
