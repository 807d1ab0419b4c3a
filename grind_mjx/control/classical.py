"""Controllers that act on the observation, written once for numpy and jax.numpy (`xp`).

Each is `act(obs, memory) -> (action, memory)` with `memory` a small array the controller
carries between steps, so the MJX batch rollout and the twin drive them the same way. An
episode's memory starts as `initial_memory(stiffness)`: the previous force error 0, and the
gains the stiffness-scheduled PI would use on that part (what that reference is told about
the episode). The PPO policy is stateless and ignores its memory; the others are told nothing.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Dict, Tuple

from grind_mjx.task import arrays
from grind_mjx.task.config import CellConfig

MEMORY_SIZE = 3
"""(previous force error N, kp, ki): the last two are the scheduled PI's gains."""

CONTROLLERS = ("none", "pi", "scheduled_pi", "ppo")
"""Every controller the project compares, in the one order used by every report and by the
per-episode index of the MJX rollouts (`training.evaluator.combined_act`)."""
COMPARED = "compared"
"""The name, in the twin's reports, of a second policy run beside `CONTROLLERS`
(`evaluate.py --compare-policy`, `grind_mjx.evaluation.compared_policy`)."""


@dataclasses.dataclass(frozen=True)
class PIGains:
    """Velocity-form PI on the normal-force error e = F - F_target (N), producing dz:

        action = -(kp * (e_t - e_{t-1}) + ki * e_t),  dz = action * dz_max

    i.e. the commanded offset u = sum dz is a PI controller of the force error. Gains are in
    action units per N. Tuned by `grind_mjx.evaluation.baselines.tune_pi` (a grid search at the nominal
    stiffness in the twin; `python bench/tune_pi.py` reruns it).
    """

    kp: float = 0.0
    ki: float = 0.5


@dataclasses.dataclass(frozen=True)
class GainSchedule:
    """PI gains per band of workpiece stiffness: the reference that knows the part.

    Band i holds the stiffness from `edges_n_per_m[i - 1]` (inclusive) to `edges_n_per_m[i]`;
    the first and last bands are open below and above. `gains[i]` was tuned on tuning episodes
    of that band (`grind_mjx.evaluation.baselines.tune_schedule`, `bench/tune_pi.py --schedule`), so the
    arm's own compliance in series with the part (about 43 kN/m at the TCP) is in the tuning.
    """

    edges_n_per_m: Tuple[float, ...]
    gains: Tuple[PIGains, ...]

    def __post_init__(self):
        if len(self.gains) != len(self.edges_n_per_m) + 1:
            raise ValueError(f"GainSchedule: {len(self.edges_n_per_m)} band edges need "
                             f"{len(self.edges_n_per_m) + 1} gains, got {len(self.gains)}")
        if list(self.edges_n_per_m) != sorted(self.edges_n_per_m):
            raise ValueError(f"GainSchedule: band edges must rise, got {self.edges_n_per_m}")

    def band(self, stiffness_n_per_m, xp):
        """The band index of each stiffness (any shape, int32)."""
        edges = xp.asarray(self.edges_n_per_m)
        return xp.sum(xp.asarray(stiffness_n_per_m)[..., None] >= edges, axis=-1).astype(xp.int32)

    def lookup(self, stiffness_n_per_m, xp):
        """(kp, ki) for each stiffness, each of the stiffness's shape."""
        band = self.band(stiffness_n_per_m, xp)
        kp = xp.asarray([g.kp for g in self.gains])
        ki = xp.asarray([g.ki for g in self.gains])
        return kp[band], ki[band]

    def to_jsonable(self) -> dict:
        return {"edges_n_per_m": list(self.edges_n_per_m),
                "gains": [{"kp": g.kp, "ki": g.ki} for g in self.gains]}

    @classmethod
    def from_jsonable(cls, data: dict) -> "GainSchedule":
        return cls(tuple(float(e) for e in data["edges_n_per_m"]),
                   tuple(PIGains(float(g["kp"]), float(g["ki"])) for g in data["gains"]))


SCHEDULE_EDGES_N_PER_M = (400.0, 711.0, 1265.0, 2249.0, 4000.0, 7113.0, 12649.0, 22494.0)
"""Band edges of the tuned schedule: nine bands over 300-30,000 N/m, one around each point of
the default sweep (the edges are the geometric midpoints between them)."""

TUNED_SCHEDULE = GainSchedule(SCHEDULE_EDGES_N_PER_M, (
    PIGains(0.0, 0.317), PIGains(0.0, 0.317), PIGains(0.0, 0.5024), PIGains(0.0, 0.5024),
    PIGains(0.1, 0.317), PIGains(0.1, 0.2), PIGains(0.1, 0.1262), PIGains(0.1, 0.0796),
    PIGains(0.0, 0.0502)))
"""The stiffness-scheduled PI's gains, tuned by `python bench/tune_pi.py --schedule` on the
adaptive preset's sensor (0-2 periods of delay, a drifting bias); bench/results/pi_schedule.json
holds the grid, the tuning episodes and every band's scores."""


def initial_memory(stiffness_n_per_m, schedule: GainSchedule, xp):
    """Every controller's memory at an episode's start, (..., MEMORY_SIZE): no previous error,
    and the scheduled PI's gains for the episode's stiffness (N/m, any shape)."""
    kp, ki = schedule.lookup(stiffness_n_per_m, xp)
    return xp.stack([xp.zeros_like(kp), kp, ki], axis=-1)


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
    """The PI baseline; memory[..., 0] holds the previous force error (N)."""
    return _pi(obs, memory, cfg, gains.kp, gains.ki, xp)


def scheduled_pi_act(obs, memory, cfg: CellConfig, xp):
    """The stiffness-scheduled PI: the gains in memory[..., 1:3], set by `initial_memory`."""
    return _pi(obs, memory, cfg, memory[..., 1], memory[..., 2], xp)


def _pi(obs, memory, cfg: CellConfig, kp, ki, xp):
    return pi_law(normal_force_from_obs(obs, cfg) - target_from_obs(obs, cfg), memory, kp, ki,
                  xp)


def pi_law(error_n, memory, kp, ki, xp):
    """One period of the PI in velocity form on the force error `error_n` (N, (...)): the
    action (..., 1), clipped to [-1, 1], and `memory` with the error stored in [..., 0]."""
    action = -(kp * (error_n - memory[..., 0]) + ki * error_n)
    memory = xp.concatenate([error_n[..., None], memory[..., 1:]], axis=-1)
    return arrays.clip(action, -1.0, 1.0, xp)[..., None], memory


def controller_table(cfg: CellConfig, gains: PIGains, ppo_act: Callable, xp) -> Dict[str, Callable]:
    """Every controller of `CONTROLLERS` as `act(obs, memory) -> (action (..., 1), memory)`.

    `ppo_act(obs) -> action (..., 1)` is the learned policy (numpy inference in the twin,
    brax's network in MJX); the others are `none_act`, `pi_act` with `gains` and
    `scheduled_pi_act`. The one table both engines' evaluations drive.
    """
    return {
        "none": lambda obs, memory: none_act(obs, memory, cfg, xp),
        "pi": lambda obs, memory: pi_act(obs, memory, cfg, gains, xp),
        "scheduled_pi": lambda obs, memory: scheduled_pi_act(obs, memory, cfg, xp),
        "ppo": lambda obs, memory: (ppo_act(obs), memory),
    }
