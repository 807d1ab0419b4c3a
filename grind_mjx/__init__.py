"""grind_mjx: train robot constant-force grinding controllers with Brax PPO on batched MJX.

Public API (see the README):
  CellConfig, HeightmapConfig, ProceduralConfig -- the cell/task config (grind_mjx.config)
  Cell                         -- a compiled cell for one or several workpieces (grind_mjx.cell)
  EpisodeParams                -- one episode's randomised parameters (grind_mjx.control)
  Twin                         -- the plain C-MuJoCo twin, no JAX (grind_mjx.twin)
  GrindEnv, make_rollout       -- the MJX environment and a jitted dz-sequence rollout
                                  (grind_mjx.env; imports JAX on first use)
  make_env, make_twin, rollout_dz -- one-call helpers (grind_mjx.api)
"""

import os as _os

# XLA's CPU fusion emitters make MJX arm models up to 1000x slower (shared/STACK.md; mujoco
# #2957, jax #33761). The flag must be set before JAX is imported, so it is set on import of
# the package, and appended to any flags the user already set.
_FLAG = "--xla_cpu_use_fusion_emitters=false"
if _FLAG not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + " " + _FLAG).strip()



def split_cpu_into_devices(count: int | None = None) -> int:
    """Makes XLA expose the CPU as `count` devices (default: the largest power of two <= the
    core count, at most 8), so that brax's pmap runs them in parallel: one MJX batch is
    single-threaded on a CPU, and two devices stepped 1.9x faster on 2 cores. Must run
    before JAX is imported; a count the user set in XLA_FLAGS is kept. Returns the count.
    """
    import sys

    flags = _os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return int(flags.split("xla_force_host_platform_device_count=")[1].split()[0])
    if "jax" in sys.modules:
        raise RuntimeError("split_cpu_into_devices() must run before JAX is imported")
    if count is None:
        cores = _os.cpu_count() or 1
        count = 1
        while count * 2 <= min(cores, 8):
            count *= 2
    _os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()
    return count


CACHE_ENV = "GRIND_MJX_CACHE"
"""Environment variable naming the compilation cache directory; "off" turns the cache off."""

# Loading a cached CPU program makes XLA log two harmless lines per program (an ERROR about
# the tuning flags +prefer-no-gather/+prefer-no-scatter, openxla/xla#44565, and a WARNING about
# version tracking). With the cache on by default they would bury every run's output, so C++
# log lines below FATAL are hidden unless the user chose a level. Must be set before JAX loads.
if _os.environ.get(CACHE_ENV, "").lower() != "off":
    _os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")


def default_cache_dir() -> str:
    """$XDG_CACHE_HOME (or ~/.cache)/grind_mjx/jax/<cpu key>.

    The key hashes the CPU model and instruction-set flags: a compiled CPU program holds
    machine code for the host's instruction set, so nodes of a cluster that share a home
    directory but not a CPU must not load each other's programs (SIGILL).
    """
    import hashlib
    import platform

    cpu = platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            lines = [ln for ln in f if ln.startswith(("model name", "flags", "Features"))]
        cpu += "".join(sorted(set(lines)))
    except OSError:  # not Linux: the processor name is what there is
        cpu += platform.processor()
    key = hashlib.sha256(cpu.encode()).hexdigest()[:12]
    root = _os.environ.get("XDG_CACHE_HOME") or _os.path.join(_os.path.expanduser("~"), ".cache")
    return _os.path.join(root, "grind_mjx", "jax", f"{platform.machine()}-{key}")


def enable_compilation_cache(path: str | None = None) -> str | None:
    """Turns on JAX's persistent compilation cache, so that a second run of the same programs
    loads them instead of spending minutes compiling on a CPU. Returns the directory, or None
    when the cache is off.

    The directory is `path`, else $GRIND_MJX_CACHE, else `default_cache_dir()`. Setting
    GRIND_MJX_CACHE=off (train.py / evaluate.py: --no-compile-cache) turns it off. Every
    program is stored, however quickly it compiled: with JAX's default threshold (1 s) a small
    program that compiled in 0.9 s on a quiet machine and in 1.1 s on a busy one was stored
    by the second run only, so whether a run compiled anything depended on the machine's load.
    (On jax 0.9.2 a cached CPU program
    compiled with XLA's fusion emitters segfaulted on load; the package turns them off, see
    above, and with them off every cached program loaded and ran.)
    """
    path = path or _os.environ.get(CACHE_ENV) or default_cache_dir()
    if path.lower() == "off":
        return None
    import jax

    _os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def disable_compilation_cache() -> None:
    """Turns the persistent cache off for this process and the processes it starts."""
    _os.environ[CACHE_ENV] = "off"


def import_mjx():
    """Imports and returns `mujoco.mjx`, without the two "Failed to import warp" lines that MJX
    prints to stdout when its optional Warp backend (CUDA only) is not installed. Where the
    `warp` package is installed its messages are kept: then a failure is worth reading. Call
    it before brax is imported (brax imports MJX)."""
    import contextlib
    import importlib.util
    import io

    if importlib.util.find_spec("warp") is None:
        with contextlib.redirect_stdout(io.StringIO()):
            import mujoco.mjx.warp  # noqa: F401
    from mujoco import mjx

    return mjx


from grind_mjx.config import CellConfig, HeightmapConfig, ProceduralConfig  # noqa: E402
from grind_mjx.cell import Cell  # noqa: E402
from grind_mjx.control import EpisodeParams  # noqa: E402
from grind_mjx.twin import Twin  # noqa: E402
from grind_mjx.batch_twin import BatchTwin  # noqa: E402

_LAZY = {"GrindEnv": "grind_mjx.env", "make_rollout": "grind_mjx.env",
         "make_env": "grind_mjx.api", "make_twin": "grind_mjx.api", "rollout_dz": "grind_mjx.api"}

__all__ = ["CellConfig", "HeightmapConfig", "ProceduralConfig", "Cell", "EpisodeParams", "Twin", "BatchTwin",
           *_LAZY]


def __getattr__(name):
    """Imports the JAX-side names on first use, so the twin stays importable without JAX."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'grind_mjx' has no attribute {name!r}")
