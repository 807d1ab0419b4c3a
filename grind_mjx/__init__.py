"""grind_mjx: train robot constant-force grinding controllers with Brax PPO on batched MJX.

The package in layers, each importing only those above it:
  task/        configs and their validation, MJCF names, surfaces, workpieces, scoring (numpy)
  control/     the control semantics, written once for numpy and jax.numpy
  twin/        the compiled cell and the C-MuJoCo twin, single and batched (no JAX)
  mjx/         the batched MJX environment, its training wrappers and rollouts (JAX)
  training/    brax's PPO run: config, presets, policy export, checkpoints, progress (JAX)
  evaluation/  judging a policy in the twin (and MJX in a child process), reports, plots
  runtime.py   XLA flags, CPU devices, compilation cache (called by the entry points)

Public API, imported on first use so that `import grind_mjx` loads nothing heavy:
  CellConfig, HeightmapConfig, MeshConfig, ProceduralConfig  the cell and task config
  RemovalConfig             the material-removal model's config (task.removal_config)
  RobotConfig               the arm: a built-in one or a user's MJCF (task.robot_config)
  Cell                      a compiled cell for one or several workpieces (twin.cell)
  EpisodeParams             one episode's randomised parameters (control.state)
  Twin, BatchTwin           the C-MuJoCo twin, one episode or many (twin)
  GrindEnv, make_rollout    the MJX environment and a jitted dz-sequence rollout (mjx; JAX)
  make_env, make_twin, rollout_dz, sample_params  one-call helpers (api)
"""

_PUBLIC = {
    "CellConfig": "grind_mjx.task.config", "HeightmapConfig": "grind_mjx.task.config",
    "ProceduralConfig": "grind_mjx.task.config", "MeshConfig": "grind_mjx.task.config",
    "RemovalConfig": "grind_mjx.task.removal_config",
    "RobotConfig": "grind_mjx.task.robot_config", "Cell": "grind_mjx.twin.cell",
    "EpisodeParams": "grind_mjx.control.state", "Twin": "grind_mjx.twin.twin",
    "BatchTwin": "grind_mjx.twin.batch_twin", "GrindEnv": "grind_mjx.mjx.env",
    "make_rollout": "grind_mjx.mjx.rollout", "make_env": "grind_mjx.api",
    "make_twin": "grind_mjx.api", "rollout_dz": "grind_mjx.api",
    "sample_params": "grind_mjx.api",
}

__all__ = list(_PUBLIC)


def __getattr__(name):
    """Imports a public name's module on first use."""
    if name in _PUBLIC:
        import importlib

        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'grind_mjx' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
