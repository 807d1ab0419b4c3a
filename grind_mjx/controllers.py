"""Controllers that act on the observation, written once for numpy and jax.numpy (`xp`).

Each is `act(obs, memory) -> (action, memory)` with `memory` a small array the controller
carries between steps (zeros at an episode's start), so the MJX batch rollout and the twin
drive them the same way. The PPO policy is stateless and ignores its memory.
"""

from __future__ import annotations

import dataclasses

from grind_mjx.config import CellConfig

MEMORY_SIZE = 1

CONTROLLERS = ("none", "pi", "ppo")
"""Every controller the project compares, in the one order used by every report and by the
index of `training.combined_act`."""


@dataclasses.dataclass(frozen=True)
class PIGains:
    """Velocity-form PI on the normal-force error e = F - F_target (N), producing dz:

        action = -(kp * (e_t - e_{t-1}) + ki * e_t),  dz = action * dz_max

    i.e. the commanded offset u = sum dz is a PI controller of the force error. Gains are in
    action units per N. Tuned by `grind_mjx.baselines.tune_pi` (a grid search at the nominal
    stiffness in the twin; see the README for the grid and the result).
    """

    kp: float = 0.0
    ki: float = 0.5


def normal_force_from_obs(obs, cfg: CellConfig):
    """Measured normal force (N) from the observation (its z-force component times F_max)."""
    return obs[..., 2] * cfg.force_limit_n


def target_from_obs(obs, cfg: CellConfig):
    """The target force (N): from the observation in "extended" mode, else the config's."""
    if cfg.observation_mode == "extended":
        return obs[..., 6] * cfg.force_limit_n
    return cfg.target_force_n


def none_act(obs, memory, cfg: CellConfig, xp):
    """No compensation: the taught path as it is (the paper's "without controller")."""
    return xp.zeros(obs.shape[:-1] + (1,)), memory


def pi_act(obs, memory, cfg: CellConfig, gains: PIGains, xp):
    """The PI baseline; memory holds the previous force error (N)."""
    error = normal_force_from_obs(obs, cfg) - target_from_obs(obs, cfg)
    prev = memory[..., 0]
    action = -(gains.kp * (error - prev) + gains.ki * error)
    return xp.clip(action, -1.0, 1.0)[..., None], error[..., None]
