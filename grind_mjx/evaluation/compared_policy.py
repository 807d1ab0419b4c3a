"""A second policy on the evaluated policy's episodes: `evaluate.py --compare-policy PATH`.

The compared policy (the default force policy beside a removal policy, say) meets the same
episodes, parts and sensor noise as every other controller, in the twin. Each policy reads
its own observation: the compared one runs in cells whose physics, episodes and removal are
the evaluated config's, and whose observation fields (`INTERFACE_FIELDS`) are those the
compared policy was trained with.
"""

from __future__ import annotations

from typing import Callable, Dict, NamedTuple, Optional, Tuple

import numpy as np

from grind_mjx import policy_io
from grind_mjx.control.classical import COMPARED
from grind_mjx.evaluation.policy_config import env_config_for, saved_env_config
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import flat_fields, with_overrides
from grind_mjx.twin.cell import Cell

FLAG = "--compare-policy"
"""evaluate.py's option that names it (in error messages)."""

INTERFACE_FIELDS = ("observation_mode", "history_length", "path_preview_steps",
                    "observe_sensor_delay", "observe_feed_speed", "observe_part_normal",
                    "removal.schedule_force", "observe_depth_force_error",
                    "force_limit_n", "torque_limit_nm", "dz_max_m")
"""The cell fields that say what a policy reads and how its action is scaled: the observation's
layout, its normalisation, and dz at action 1. The compared policy keeps its own values of
these; every other field is the evaluated config's."""


def interface_of(cfg: CellConfig, policy_cfg: CellConfig) -> CellConfig:
    """`cfg` with `INTERFACE_FIELDS` taken from `policy_cfg`."""
    own = flat_fields(policy_cfg)
    return with_overrides(cfg, {name: own[name] for name in INTERFACE_FIELDS})


def compared_cells(policy: policy_io.NumpyPolicy, cells: Dict[str, Cell]) -> Dict[str, Cell]:
    """The cells the compared `policy` runs in: one per evaluated cell (`interface_of` its
    config and the policy's saved one). Raises PolicyFileError when the observation built does
    not match the policy's, before anything runs."""
    own = saved_env_config(policy)
    try:
        return {wp: Cell.build(wp, env_config_for(policy, interface_of(cell.cfg, own)))
                for wp, cell in cells.items()}
    except policy_io.PolicyFileError as exc:
        raise policy_io.PolicyFileError(f"{FLAG}: {exc}") from None


class Compared(NamedTuple):
    """The compared policy, loaded: its path, its numpy network and its cells by part."""

    path: str
    policy: policy_io.NumpyPolicy
    cells: Dict[str, Cell]


def load(path: str, cells: Dict[str, Cell]) -> Compared:
    """The policy at `path` ready to run beside the evaluated `cells` (`compared_cells`);
    PolicyFileError for a missing file or an observation it cannot read."""
    policy = policy_io.load(path, FLAG)
    return Compared(path, policy, compared_cells(policy, cells))


def controllers(table: Dict[str, Callable], cell: Cell, part: str,
                compared: Optional[Compared]) -> Dict[str, Tuple[Cell, Callable]]:
    """name -> (the cell it runs in, `act(obs, memory) -> (action, memory)`): every controller
    of `table` in `cell`, then, if given, the compared policy (numpy inference) in its own
    cell of `part`."""
    out = {name: (cell, act) for name, act in table.items()}
    if compared is not None:
        policy = compared.policy
        out[COMPARED] = (compared.cells[part],
                         lambda obs, memory: (np.asarray(policy(obs)), memory))
    return out
