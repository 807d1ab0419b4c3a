"""What an exported policy was trained with, read from its policy.json: the cell config, the
ppo config's scoring, and the cells it is evaluated in (no JAX here)."""

from __future__ import annotations

from typing import Dict, NamedTuple, Optional

from grind_mjx import policy_io
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import from_jsonable, with_paths_relative_to
from grind_mjx.training.run_config import PPOConfig
from grind_mjx.twin.cell import Cell


class Scoring(NamedTuple):
    """How episodes are scored: the settling time excluded (s) and the band's half width (N)."""

    settle_s: float
    band_n: float

    @classmethod
    def of(cls, policy: policy_io.NumpyPolicy) -> "Scoring":
        """The scoring the policy was trained and validated with (its saved ppo config)."""
        ppo = trained_ppo_config(policy)
        return cls(float(ppo.settle_s), float(ppo.band_n))


def trained_ppo_config(policy: policy_io.NumpyPolicy) -> PPOConfig:
    """The policy's saved ppo config (defaults for fields an older policy.json lacks)."""
    return from_jsonable(PPOConfig, policy.meta.get("ppo_config", {}))


def saved_env_config(policy: policy_io.NumpyPolicy) -> CellConfig:
    """The cell config the policy was trained on (its policy.json), with a height map named
    relative to the policy's folder resolved there."""
    cfg = from_jsonable(CellConfig, policy.meta["env_config"])
    return with_paths_relative_to(cfg, policy.directory) if policy.directory else cfg


def env_config_for(policy: policy_io.NumpyPolicy, cfg: Optional[CellConfig] = None) -> CellConfig:
    """`cfg` (default: the config the policy was trained on), validated; its observation layout
    must be the policy's."""
    cfg = (cfg or saved_env_config(policy)).validate()
    trained = policy.meta["observation"]["mode"]
    if cfg.observation_mode != trained or cfg.observation_size != policy.observation_size:
        raise policy_io.PolicyFileError(
            f"env.observation_mode: the policy was trained on the {trained!r} observation "
            f"({policy.observation_size} numbers); this evaluation builds "
            f"{cfg.observation_mode!r} ({cfg.observation_size})")
    return cfg


def evaluated_cells(policy, cfg: CellConfig, workpieces=None) -> Dict[str, Cell]:
    """The one-part cells evaluated: `workpieces`, or those the policy was trained on."""
    return {w: Cell.build(w, cfg) for w in (workpieces or trained_ppo_config(policy).workpieces)}
