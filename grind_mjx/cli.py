"""Command lines of train.py and evaluate.py, parsed by tyro (no JAX here).

A script's arguments are a frozen dataclass; its `env` and `ppo` fields are the config
dataclasses (`CellConfig`, `PPOConfig`), so every leaf field is a flag `--env.<field> VALUE`
(nested: `--env.heightmap.path`), with the field's docstring (units included) and its default
as help. A list field takes several values (`--env.stiffness_range_n_per_m 500 9000`,
`--ppo.workpieces planar curved`); a boolean is a pair of flags (`--ppo.normalize_observations`
/ `--ppo.no_normalize_observations`). Hyphens and underscores are both accepted.

Two layers of errors, both exit code 2 and name the field: tyro refuses a value of the wrong
type or an unknown flag; the config's own `validate()` (ranges, consistency between fields)
runs next, before anything compiles, and `fail` reports it.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import List, NoReturn, Optional, Sequence, Type, TypeVar

import tyro

from grind_mjx.config import CellConfig
from grind_mjx.train_config import PPOConfig

T = TypeVar("T")
CONFIG_SECTIONS = ("env", "ppo")


@dataclasses.dataclass(frozen=True)
class TrainArgs:
    """The arguments of train.py."""

    env: CellConfig = CellConfig()
    ppo: PPOConfig = PPOConfig()
    run_dir: Optional[str] = None
    """Directory for the run's outputs (default: runs/<date-time>); must not exist or be empty."""
    resume: Optional[str] = None
    """Continue the run in this directory from its newest complete checkpoint, with its saved
    config; only --ppo.num_timesteps (to extend the run) may be given with it."""
    plots: bool = True
    """Draw the PNG figures (--no-plots skips them)."""


@dataclasses.dataclass(frozen=True)
class EnvArgs:
    """`--env.<field>` overrides of a policy's saved cell config (evaluate.py)."""

    env: CellConfig = CellConfig()


def parse(cls: Type[T], argv: Optional[Sequence[str]], description: str,
          default: Optional[T] = None, prog: Optional[str] = None) -> T:
    """Parses `argv` (default: sys.argv[1:]) into `cls`; exits 2 on a bad value or flag."""
    return tyro.cli(cls, args=argv, description=description, default=default, prog=prog,
                    use_underscores=True)


def given_fields(argv: Optional[Sequence[str]]) -> List[str]:
    """The dotted config fields a command line names: ["--ppo.num-envs", "64"] ->
    ["ppo.num_envs"] (so that a resume can refuse the ones it would have to ignore)."""
    argv = sys.argv[1:] if argv is None else argv
    out = []
    for arg in argv:
        name = arg[2:].split("=", 1)[0].replace("-", "_") if arg.startswith("--") else ""
        if name.split(".", 1)[0] in CONFIG_SECTIONS and "." in name:
            out.append(name)
    return out


def fail(message: str) -> NoReturn:
    """Prints a usage error and exits with code 2 (argparse's and tyro's convention)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)
