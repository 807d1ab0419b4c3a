"""The process's JAX runtime: XLA's flags, the CPU split into devices, the persistent
compilation cache and a quiet import of MJX.

The entry points (train.py, evaluate.py's MJX child, the benchmarks) call `set_xla_flags()` and
`split_cpu_into_devices()` before anything imports JAX; the MJX modules call `set_xla_flags()`
on import as well, so a library user who builds an environment gets the fast flag too. Nothing
here imports JAX at module level.
"""

import os
import sys
import warnings

FAST_CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"
"""XLA's CPU fusion emitters make MJX arm models up to 1000x slower (mujoco #2957, jax #33761)."""

CACHE_ENV = "GRIND_MJX_CACHE"
"""Environment variable naming the compilation cache directory; "off" turns the cache off."""


def set_xla_flags() -> None:
    """Adds `FAST_CPU_FLAG` to XLA_FLAGS (keeping the user's flags) and hides XLA's C++ log
    lines below FATAL unless the user chose a level. Idempotent.

    XLA reads its flags when JAX first starts its backend; if that already happened without
    the flag, a warning says so (the run works, but MJX steps on a CPU far slower).

    The log level: loading a cached CPU program makes XLA log two harmless lines per program
    (an ERROR about the tuning flags +prefer-no-gather/+prefer-no-scatter, openxla/xla#44565,
    and a WARNING about version tracking); with the cache on by default they would bury every
    run's output.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if FAST_CPU_FLAG not in flags:
        os.environ["XLA_FLAGS"] = (flags + " " + FAST_CPU_FLAG).strip()
        if _backend_started():
            warnings.warn("JAX started its backend before grind_mjx set "
                          f"{FAST_CPU_FLAG}: MJX arm models may step very slowly on a CPU; "
                          "import grind_mjx (or set XLA_FLAGS) before using JAX",
                          RuntimeWarning, stacklevel=2)
    if os.environ.get(CACHE_ENV, "").lower() != "off":
        os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")


def _backend_started() -> bool:
    """Whether JAX has created its backends (after which XLA_FLAGS no longer apply)."""
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge._backends)  # noqa: SLF001 - no public query exists
    except (ImportError, AttributeError):
        return False


def split_cpu_into_devices(count: int | None = None) -> int:
    """Makes XLA expose the CPU as `count` devices (default: the largest power of two <= the
    core count, at most 8), so that brax's pmap runs them in parallel: one MJX batch is
    single-threaded on a CPU. Must run before JAX is imported; a count the user set in
    XLA_FLAGS is kept. Returns the count.
    """
    set_xla_flags()
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return int(flags.split("xla_force_host_platform_device_count=")[1].split()[0])
    if "jax" in sys.modules:
        raise RuntimeError("split_cpu_into_devices() must run before JAX is imported")
    if count is None:
        cores = os.cpu_count() or 1
        count = 1
        while count * 2 <= min(cores, 8):
            count *= 2
    os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()
    return count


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
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(root, "grind_mjx", "jax", f"{platform.machine()}-{key}")


def enable_compilation_cache(path: str | None = None) -> str | None:
    """Turns on JAX's persistent compilation cache, so that a second run of the same programs
    loads them instead of spending minutes compiling on a CPU. Returns the directory, or None
    when the cache is off.

    The directory is `path`, else $GRIND_MJX_CACHE, else `default_cache_dir()`. Setting
    GRIND_MJX_CACHE=off (train.py / evaluate.py: --no-compile-cache) turns it off. Every
    program is stored, however quickly it compiled: with JAX's default threshold (1 s) a small
    program that compiles in a little less than that on a quiet machine and a little more on
    a busy one would be stored by the second run only, so whether a run compiled anything
    would depend on the machine's load.
    (On jax 0.9.2 a cached CPU program compiled with XLA's fusion emitters segfaulted on load;
    `set_xla_flags` turns them off, and with them off every cached program loaded and ran.)
    """
    path = path or os.environ.get(CACHE_ENV) or default_cache_dir()
    if path.lower() == "off":
        return None
    import jax

    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path


def disable_compilation_cache() -> None:
    """Turns the persistent cache off for this process and the processes it starts."""
    os.environ[CACHE_ENV] = "off"


def import_mjx():
    """Imports and returns `mujoco.mjx`, without the two "Failed to import warp" lines that MJX
    prints to stdout when its optional Warp backend (CUDA only) is not installed. Where the
    `warp` package is installed its messages are kept: then a failure is worth reading. Call
    it before brax is imported (brax imports MJX)."""
    import contextlib
    import importlib.util
    import io

    set_xla_flags()
    if importlib.util.find_spec("warp") is None:
        with contextlib.redirect_stdout(io.StringIO()):
            import mujoco.mjx.warp  # noqa: F401
    from mujoco import mjx

    return mjx
