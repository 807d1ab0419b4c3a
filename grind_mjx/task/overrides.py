"""Config dataclasses from Python and to and from JSON: overrides by dotted field name, and
the form config.json and policy.json store."""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Mapping, Optional


def flat_fields(obj: Any, prefix: str = "") -> dict:
    """Dotted name -> value for every leaf field of a (nested) config dataclass."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(flat_fields(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def _checked(name: str, value: Any, current: Any) -> Any:
    """`value` as the type of the field's current value (int -> float, list -> tuple);
    ValueError naming the field for a value of another type."""
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be True or False, got {value!r}")
    elif isinstance(current, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    elif isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        return float(value)
    elif isinstance(current, tuple):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name} must be a list or tuple, got {value!r}")
        return _to_tuple(value)
    elif isinstance(current, str) and not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _to_tuple(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_to_tuple(v) for v in value)
    return value


def with_overrides(obj: Any, overrides: Optional[Mapping[str, Any]], _prefix: str = "") -> Any:
    """Returns a copy of a config dataclass with fields replaced, e.g.
    `with_overrides(CellConfig(), {"target_force_n": 12, "heightmap.path": "part.npy"})`.

    Names may be dotted for nested configs; a whole nested config may be given as a dataclass.
    Unknown names and values of the wrong type raise ValueError naming the field.
    """
    if not overrides:
        return obj
    known = flat_fields(obj)
    nested: dict = {}
    direct = {}
    for name, value in overrides.items():
        if dataclasses.is_dataclass(value) and dataclasses.is_dataclass(getattr(obj, name, None)):
            direct[name] = value  # a whole nested config, e.g. heightmap=HeightmapConfig(...)
            continue
        if name not in known:
            raise ValueError(f"unknown config field {_prefix + name!r}; known fields: "
                             f"{sorted(known)}")
        head, _, rest = name.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            nested[head] = _checked(_prefix + name, value, known[name])
    changes = dict(direct)
    for head, value in nested.items():
        if isinstance(value, dict):
            changes[head] = with_overrides(getattr(obj, head), value, f"{_prefix}{head}.")
        else:
            changes[head] = value
    return dataclasses.replace(obj, **changes)


def with_paths_relative_to(cfg, base_dir: str):
    """`cfg` with a relative `heightmap.path`, `mesh.path`, `mesh.path_file` and `robot.mjcf`
    resolved against `base_dir`: a run directory and its exported policy keep their own copies
    of the user's map, mesh and arm and
    name them relative to themselves (`training.run_dir.stage_user_files`), so they stay
    usable when moved."""
    def resolved(path):
        if not path or os.path.isabs(path):
            return path
        return os.path.join(os.path.abspath(base_dir), path)

    return dataclasses.replace(
        cfg, heightmap=dataclasses.replace(cfg.heightmap, path=resolved(cfg.heightmap.path)),
        mesh=dataclasses.replace(cfg.mesh, path=resolved(cfg.mesh.path),
                                 path_file=resolved(cfg.mesh.path_file)),
        robot=dataclasses.replace(cfg.robot, mjcf=resolved(cfg.robot.mjcf)))


def to_jsonable(obj: Any) -> Any:
    """A config dataclass as nested dicts and lists (for config.json and policy.json)."""
    return json_roundtrip(dataclasses.asdict(obj))


def json_roundtrip(value: Any) -> Any:
    """`value` with every tuple a list, as JSON reads it back."""
    if isinstance(value, dict):
        return {k: json_roundtrip(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_roundtrip(v) for v in value]
    return value


def from_jsonable(cls: type, data: Mapping[str, Any]) -> Any:
    """Inverse of `to_jsonable` for a config dataclass; unknown keys raise ValueError. Keys
    the class lists in `RETIRED_FIELDS` (fields of older versions) are dropped, and a key of
    `ABSENT_FIELDS_MEAN` that `data` lacks takes the value given there, not the default."""
    kwargs = {k: v for k, v in getattr(cls, "ABSENT_FIELDS_MEAN", {}).items() if k not in data}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in data.items():
        if key in getattr(cls, "RETIRED_FIELDS", ()):
            continue
        if key not in fields:
            raise ValueError(f"unknown config field {key!r} for {cls.__name__}")
        default = getattr(cls(), key)
        if dataclasses.is_dataclass(default):
            kwargs[key] = from_jsonable(type(default), value)
        elif isinstance(default, tuple):
            kwargs[key] = _to_tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)
