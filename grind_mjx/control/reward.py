"""The reward (the paper's eq. 12 and the optional terms): named, unscaled terms and the one
place their weights are applied (numpy or jax.numpy)."""

from __future__ import annotations

from typing import Dict

from grind_mjx.task.config import CellConfig

def reward_terms(normal_force_n, target_force_n, terminated, steps_left, action_change,
                 cfg: CellConfig, xp, removal_terms=None) -> Dict[str, object]:
    """Unscaled named reward terms.

    force_error: -|F_n - F_target| / F_target (eq. 12, normalised by the target), floored at
      -max_step_penalty so a wild state cannot swamp the return.
    termination: -max_step_penalty for every step the early end forfeits, so that ending an
      episode is never better than staying in it.
    action_rate: -(a_t - a_(t-1))^2, `action_change` squared (action units, a in [-1, 1]).
    force_precision: exp(-((F_n - F_target) / precision_width_n)^2), in (0, 1]; 0 for a
      non-finite force.
    removal_terms: {"depth_error", "overcut"} as given (`grind_mjx.control.removal`'s
      functions of those names), terms only with removal on (without it the terms, and so a
      compiled program's outputs, are as they were before removal existed).
    """
    error = xp.abs(normal_force_n - target_force_n) / target_force_n
    force_error = -xp.minimum(error, cfg.max_step_penalty)
    force_error = xp.where(xp.isfinite(force_error), force_error, -cfg.max_step_penalty)
    termination = -cfg.max_step_penalty * steps_left * terminated
    precision = xp.exp(-xp.square((normal_force_n - target_force_n) / cfg.precision_width_n))
    return {"force_error": force_error, "termination": termination,
            "action_rate": -xp.square(action_change),
            "force_precision": xp.where(xp.isfinite(precision), precision, 0.0),
            **(removal_terms or {})}


def total_reward(terms: Dict[str, object], cfg: CellConfig):
    """The weighted sum of the named terms: the one place where weights are applied."""
    scales = cfg.reward_scale_map
    return sum(scales[name] * value for name, value in terms.items())
