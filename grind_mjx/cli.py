"""Command-line parsing shared by train.py and evaluate.py: one flag per config field.

Every leaf field of the config dataclasses becomes `--<section>.<field> VALUE` (JSON for
lists and booleans), listed by `--help` with its default and docstring. Bad values exit with
code 2 and a message naming the field.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Any, Dict, NoReturn

from grind_mjx.config import field_docs, flat_fields


def add_config_flags(parser: argparse.ArgumentParser, section: str, cfg: Any) -> None:
    """Adds `--section.field` flags (strings, parsed later) for every leaf field of `cfg`."""
    group = parser.add_argument_group(f"{section} config")
    docs = _all_docs(cfg)
    for name, default in flat_fields(cfg).items():
        shown = json.dumps(default) if not isinstance(default, str) else repr(default)
        text = f"{docs.get(name, '')} (default: {shown})".replace("%", "%%")  # argparse formats help
        group.add_argument(f"--{section}.{name}", dest=f"{section}.{name}", default=None,
                           metavar="V", help=text)


def overrides(args: argparse.Namespace, section: str) -> Dict[str, str]:
    """The `--section.field` values given on the command line, keyed by dotted field name."""
    prefix = f"{section}."
    return {k[len(prefix):]: v for k, v in vars(args).items()
            if k.startswith(prefix) and v is not None}


def fail(message: str) -> NoReturn:
    """Prints a usage error and exits with code 2 (argparse's convention)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def _all_docs(cfg: Any, prefix: str = "") -> Dict[str, str]:
    docs = {f"{prefix}{k}": v for k, v in field_docs(type(cfg)).items()}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            docs.update(_all_docs(value, f"{prefix}{f.name}."))
    return docs
