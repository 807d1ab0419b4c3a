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

from grind_mjx.task.config import CellConfig
from grind_mjx.training import presets
from grind_mjx.training.run_config import PPOConfig

T = TypeVar("T")
CONFIG_SECTIONS = ("env", "ppo")


@dataclasses.dataclass(frozen=True)
class TrainArgs:
    """The arguments of train.py."""

    env: CellConfig = CellConfig()
    ppo: PPOConfig = PPOConfig()
    preset: str = "cpu"
    """A named setup whose values replace the defaults below; --env.*/--ppo.* flags still
    override it (the presets are listed above)."""
    config: Optional[str] = None
    """A JSON file whose "env" (and "ppo") blocks of config fields replace the preset's, as
    `calibrate.py fit` writes cell.json; --env.*/--ppo.* flags still override it."""
    run_dir: Optional[str] = None
    """Directory for the run's outputs (default: runs/<date-time>); must not exist or be empty."""
    resume: Optional[str] = None
    """Continue the run in this directory from its newest complete checkpoint, with its saved
    config; only --ppo.num_timesteps (to extend the run) may be given with it."""
    plots: bool = True
    """Draw the PNG figures (--no-plots skips them)."""
    coordinator: Optional[str] = None
    """Multi-process run: HOST:PORT of process 0's coordination service (else
    $JAX_COORDINATOR_ADDRESS). Every process gets the same flags but its own --process-id."""
    num_processes: Optional[int] = None
    """Multi-process run: the number of processes (else $JAX_NUM_PROCESSES)."""
    process_id: Optional[int] = None
    """Multi-process run: this process's index, 0 writes the run directory (else
    $JAX_PROCESS_ID)."""
    compile_cache: bool = True
    """Keep compiled programs in JAX's persistent cache, so a second run skips compiling
    (directory: $GRIND_MJX_CACHE, default ~/.cache/grind_mjx/jax/<cpu>; --no-compile-cache
    turns it off, as GRIND_MJX_CACHE=off does)."""


@dataclasses.dataclass(frozen=True)
class EnvArgs:
    """`--env.<field>` overrides of a policy's saved cell config (evaluate.py)."""

    env: CellConfig = CellConfig()


def parse(cls: Type[T], argv: Optional[Sequence[str]], description: str,
          default: Optional[T] = None, prog: Optional[str] = None) -> T:
    """Parses `argv` (default: sys.argv[1:]) into `cls`; exits 2 on a bad value or flag."""
    return tyro.cli(cls, args=argv, description=description, default=default, prog=prog,
                    use_underscores=True)


def parse_train_args(argv: Optional[Sequence[str]], description: str) -> TrainArgs:
    """train.py's arguments: the preset named by --preset (default "cpu") sets the config's
    defaults, then every --env.*/--ppo.* flag overrides them. Exits 2 on an unknown preset,
    naming the ones there are, and on --preset with --resume."""
    name = preset_name(argv)
    try:
        env, ppo = presets.get(name).configs()
    except ValueError as exc:
        fail(str(exc))
    config = flag_value(argv, "--config")
    if config:
        env, ppo = with_config_file(config, env, ppo)
    args = parse(TrainArgs, argv, prog="train.py",
                 description=f"{description}\nPresets (--preset NAME):\n{presets.describe()}",
                 default=TrainArgs(env=env, ppo=ppo, preset=name, config=config))
    if args.resume and preset_name(argv, default=None) is not None:
        fail("--resume continues the run with its saved config; --preset would change it")
    if args.resume and config:
        fail("--resume continues the run with its saved config; --config would change it")
    return args


def preset_name(argv: Optional[Sequence[str]], default: str = "cpu") -> Optional[str]:
    """The value of --preset in `argv` (default: sys.argv[1:]): `default` if absent, None if
    the flag has no value. Read before the full parse, because a preset sets the defaults."""
    return flag_value(argv, "--preset", default)


def flag_value(argv: Optional[Sequence[str]], flag: str,
               default: Optional[str] = None) -> Optional[str]:
    """The value of `flag` in `argv` (default: sys.argv[1:]): `default` if absent, None if
    the flag has no value."""
    argv = list(sys.argv[1:] if argv is None else argv)
    for i, arg in enumerate(argv):
        if arg.startswith(flag + "="):
            return arg.split("=", 1)[1]
        if arg == flag:
            return argv[i + 1] if i + 1 < len(argv) else None
    return default


def with_config_file(path: str, env: CellConfig, ppo: PPOConfig):
    """(env, ppo) with the "env" and "ppo" blocks of the JSON file `path` applied (nested
    objects or dotted names); exits 2 naming the file and the field."""
    import json

    from grind_mjx.task.overrides import with_overrides

    try:
        with open(path) as f:
            document = json.load(f)
        if not isinstance(document, dict) or not {"env", "ppo"} & set(document):
            raise ValueError('no "env" or "ppo" block of config fields')
        return (with_overrides(env, _dotted(document.get("env", {}))),
                with_overrides(ppo, _dotted(document.get("ppo", {}))))
    except (OSError, ValueError) as exc:
        fail(f"--config {path}: {exc}")


def _dotted(block, prefix: str = "") -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}."""
    out = {}
    for key, value in block.items():
        if isinstance(value, dict):
            out.update(_dotted(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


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
