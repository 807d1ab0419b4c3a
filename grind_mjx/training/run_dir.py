"""The run directory: checked before anything compiles, resumed with its saved config, and
written atomically (config.json, the user's part file, JSON results)."""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, Dict

from grind_mjx import policy_io
from grind_mjx.task.overrides import from_jsonable, with_paths_relative_to
from grind_mjx.training.checkpoints import RunCheckpoints
from grind_mjx.training.run_config import RunConfig

RESUME_SAFE_FIELDS = ("ppo.num_timesteps",)
"""Config fields a resume may change (to extend a run); every other one is the saved run's."""


class RunDirError(ValueError):
    """A run directory cannot be used as asked (exists, missing, corrupt); nothing was written."""


def prepare_run_dir(run_dir: str, run_cfg: RunConfig, resume: bool, given_fields=()):
    """Checks the directory before anything compiles. Returns (run_cfg, (step, params) or None).

    On a resume the saved config is used. `given_fields` are the dotted names
    ("ppo.num_timesteps") the user set in `run_cfg`: on a resume they may only be
    `RESUME_SAFE_FIELDS`, whose values are then taken from `run_cfg`; any other raises RunDirError
    naming it.
    """
    config_path = os.path.join(run_dir, "config.json")
    if not resume:
        if os.path.exists(run_dir) and os.listdir(run_dir):
            raise RunDirError(f"--run-dir {run_dir!r} exists and is not empty; choose a new "
                              f"directory or continue it with --resume {run_dir}")
        return run_cfg, None
    unsafe = sorted(set(given_fields) - set(RESUME_SAFE_FIELDS))
    if unsafe:
        raise RunDirError(
            f"--resume continues the run with its saved config; "
            f"{', '.join('--' + n for n in unsafe)} would change it. Only "
            f"{', '.join('--' + n for n in RESUME_SAFE_FIELDS)} may be given with --resume "
            f"(to extend the run); start a new run to change anything else")
    if not os.path.isdir(run_dir):
        raise RunDirError(f"--resume: no run directory {run_dir!r}")
    try:
        with open(config_path) as f:
            saved = json.load(f)
        saved_cfg = RunConfig(env=from_jsonable(type(run_cfg.env), saved["config"]["env"]),
                              ppo=from_jsonable(type(run_cfg.ppo), saved["config"]["ppo"]))
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise RunDirError(f"--resume: {config_path!r} is missing or corrupt ({exc})") from None
    saved_cfg = dataclasses.replace(saved_cfg, env=with_paths_relative_to(saved_cfg.env, run_dir))
    for name in given_fields:  # only safe ones are left
        section, field = name.split(".", 1)
        saved_cfg = dataclasses.replace(saved_cfg, **{section: dataclasses.replace(
            getattr(saved_cfg, section), **{field: getattr(getattr(run_cfg, section), field)})})
    run_cfg = saved_cfg
    try:
        ckpts = RunCheckpoints(run_dir, create=False)
        step = ckpts.latest_step()
        params = None if step is None else ckpts.load(step)
        ckpts.close()
    except Exception as exc:  # noqa: BLE001 - any unreadable checkpoint is the same user error
        raise RunDirError(f"--resume: the checkpoints in {run_dir!r} are unreadable "
                          f"({exc})") from None
    if step is None:
        raise RunDirError(f"--resume: {run_dir!r} holds no complete checkpoint yet; start it anew")
    return run_cfg, (step, params)


PART_FILE_STEM = "part"
"""A run keeps its copy of the user's height map as part.npy or part.png, of a CAD part as
part_mesh.stl (.obj, .ply) and of its path file as part_path.csv."""
ROBOT_DIR = "robot"
"""A run keeps its copy of the user's arm (its MJCF and the files it reads) in robot/."""


def stage_user_files(run_cfg: RunConfig, run_dir: str) -> RunConfig:
    """Copies the user's height map or mesh (if the run trains on one) and the user's arm (if any)
    into `run_dir` and returns the config that names the copies relative to the run directory,
    as config.json and policy.json store it: the run and its policy stay evaluable after they
    are moved, and the originals may change or go. Each copy is written atomically."""
    env = run_cfg.env
    path = env.heightmap.path
    if "heightmap" in run_cfg.ppo.workpieces and path:
        name = PART_FILE_STEM + os.path.splitext(path)[1].lower()
        _copy(path, os.path.join(run_dir, name))
        env = dataclasses.replace(env, heightmap=dataclasses.replace(env.heightmap, path=name))
    if "mesh" in run_cfg.ppo.workpieces and env.mesh.path:
        copies = {}
        for field, stem in (("path", "_mesh"), ("path_file", "_path")):
            source = getattr(env.mesh, field)
            if source:
                name = PART_FILE_STEM + stem + os.path.splitext(source)[1].lower()
                _copy(source, os.path.join(run_dir, name))
                copies[field] = name
        env = dataclasses.replace(env, mesh=dataclasses.replace(env.mesh, **copies))
    if env.robot.mjcf:
        from grind_mjx.twin import scene

        source_dir = os.path.dirname(os.path.abspath(env.robot.mjcf))
        files = scene.files_of(env.robot)
        for rel in files:
            _copy(os.path.join(source_dir, rel), os.path.join(run_dir, ROBOT_DIR, rel))
        env = dataclasses.replace(env, robot=dataclasses.replace(
            env.robot, mjcf=os.path.join(ROBOT_DIR, files[0])))
    return dataclasses.replace(run_cfg, env=env)


def _copy(source: str, dest: str) -> None:
    if os.path.abspath(source) == os.path.abspath(dest):  # a resume already reads the copy
        return
    with open(source, "rb") as src:
        data = src.read()
    os.makedirs(os.path.dirname(dest), exist_ok=True)
    policy_io.atomic_write(dest, lambda f: f.write(data))


def versions() -> Dict[str, str]:
    from importlib import metadata

    return {p: metadata.version(p) for p in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax",
                                             "optax", "flax", "orbax-checkpoint", "numpy")}


def write_json(path: str, data: Any) -> None:
    """Writes JSON atomically (temporary file + rename)."""
    policy_io.atomic_write(path, lambda f: f.write(json.dumps(data, indent=2).encode()))
