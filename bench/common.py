"""What every benchmark shares: where results go and their metadata, the machine, the "alone"
check, timing and the episode sets. (How a section of the results page is written: page.py.)

Every result is a folder `bench/results/<benchmark>/<variant>/` holding its data files and a
`meta.json`: the command, the commit (with `+dirty` when the tree had uncommitted changes),
the date, the machine (CPU model, cores, GPU) and whether it ran alone (the one-minute load
average under 0.5 when it started; `GRIND_MJX_BENCH_ALONE=0/1` overrides), and its status:
"current" (what docs/results.md shows), "superseded" or "dropped" (one line each in
docs/experiments.md, with its conclusion). A variant measured on code that is not in the
repository carries `"code_in_repository": false`: the pages show its command as run, not as
one to run. numpy-free, so `python bench/report.py` runs without the project's engines.
"""

from __future__ import annotations

import glob
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Callable, List, Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")
STATUSES = ("current", "superseded", "dropped")
_LOAD_AT_IMPORT = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)  # grind_mjx, however a benchmark is started


@dataclass(frozen=True)
class About:
    """What `python -m bench list` and bench/report.py read of a benchmark module (its ABOUT)."""

    title: str
    """Its section's heading on docs/results.md."""
    description: str
    """One line: what it measures."""
    command: Optional[str] = None
    """Its default command; None for a concluded study, whose script was removed."""
    minutes: Optional[float] = None
    """About how long its default command takes on 2 CPU cores."""
    results: Optional[str] = None
    """Its folder under bench/results/ (default: the module's name)."""
    removed_after: Optional[str] = None
    """A concluded study's last commit with its script."""


# ---------------------------------------------------------------------------------------------
# WHERE RESULTS GO


def default_dir(benchmark: str) -> str:
    """bench/results/<benchmark>/<date-time>/: a new variant folder for a new measurement."""
    return os.path.join(RESULTS, benchmark, time.strftime("%Y-%m-%d-%H%M"))


def latest(benchmark: str, name: str = "result.json") -> Optional[str]:
    """The file `name` of a benchmark's newest "current" result, or None."""
    found = []
    bench_dir = os.path.join(RESULTS, benchmark)
    for variant in os.listdir(bench_dir) if os.path.isdir(bench_dir) else ():
        meta_path, path = (os.path.join(bench_dir, variant, n) for n in ("meta.json", name))
        if os.path.isfile(meta_path) and os.path.isfile(path):
            meta = read_json(meta_path)
            if meta.get("status") == "current":
                found.append((meta.get("date", ""), path))
    return max(found)[1] if found else None


REQUIRED_META = ("benchmark", "variant", "command", "commit", "date", "machine", "alone",
                 "status")


def load_results(results_dir: str = RESULTS) -> List[dict]:
    """Every result: {"meta", "dir" (relative to the repository), "files": {name: path}}.
    Raises ValueError naming a folder whose meta.json lacks a required field."""
    out = []
    found = glob.glob(os.path.join(results_dir, "*", "*", "meta.json"))
    for meta_path in sorted(found, key=lambda p: p.split(os.sep)[-3:-1]):
        folder = os.path.dirname(meta_path)
        meta = read_json(meta_path)
        missing = [k for k in REQUIRED_META if k not in meta]
        if missing:
            raise ValueError(f"{os.path.relpath(meta_path, ROOT)}: missing {missing}")
        files = {n: os.path.join(folder, n) for n in sorted(os.listdir(folder))
                 if n != "meta.json"}
        out.append({"meta": meta, "dir": os.path.relpath(folder, ROOT), "files": files})
    for folder in glob.glob(os.path.join(results_dir, "*", "*")):
        if os.path.isdir(folder) and not os.path.isfile(os.path.join(folder, "meta.json")):
            raise ValueError(f"{os.path.relpath(folder, ROOT)}: no meta.json")
    return out


def machine() -> dict:
    """The CPU model, the core count and the GPUs (nvidia-smi's names)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    try:
        out = subprocess.run(["nvidia-smi", "-L"], capture_output=True, text=True, timeout=10)
        gpus = [ln.split(" (UUID")[0] for ln in out.stdout.splitlines() if ln.strip()] or None
    except (OSError, subprocess.SubprocessError):
        gpus = None
    return {"cpu": cpu, "cores": os.cpu_count(), "gpu": gpus, "platform": platform.platform()}


def commit() -> Optional[str]:
    """HEAD's hash, `+dirty` when the work tree differs from it; None outside a checkout."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=ROOT, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, cwd=ROOT).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def ran_alone() -> Optional[bool]:
    """Whether the machine was idle when the benchmark started (None: unknown)."""
    flag = os.environ.get("GRIND_MJX_BENCH_ALONE")
    if flag in ("0", "1"):
        return flag == "1"
    return None if _LOAD_AT_IMPORT is None else _LOAD_AT_IMPORT < 0.5


def write_json(path: str, data) -> None:
    """Writes `data` to `path` atomically (a reader never sees half a file)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump(data, f, indent=1)
        f.write("\n")
    os.replace(path + ".tmp", path)


def save(path: str, data, status: str = "current", conclusion: str = "") -> str:
    """Writes `data` as JSON to `path` and the folder's meta.json beside it."""
    write_json(path, data)
    write_meta(os.path.dirname(os.path.abspath(path)), status, conclusion)
    return path


def save_result(folder: str, data) -> str:
    """`save` to `folder`/result.json, the file most benchmarks write."""
    return save(os.path.join(folder, "result.json"), data)


def write_meta(folder: str, status: str = "current", conclusion: str = "",
               argv: Optional[list] = None) -> str:
    """Writes `folder`/meta.json for the result just written there; returns its path."""
    if status not in STATUSES:
        raise ValueError(f"status must be one of {list(STATUSES)}, got {status!r}")
    argv = sys.argv if argv is None else argv
    script = os.path.relpath(os.path.abspath(argv[0]), ROOT) if argv else "?"
    meta = {"benchmark": os.path.basename(os.path.dirname(os.path.abspath(folder))),
            "variant": os.path.basename(os.path.abspath(folder)),
            "command": shlex.join(["python", script, *argv[1:]]),
            "commit": commit(), "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": machine(), "alone": ran_alone(), "status": status}
    env = {k: os.environ[k] for k in ("GRIND_MJX_CACHE", "XLA_FLAGS") if k in os.environ}
    if env:
        meta["environment"] = env
    if conclusion:
        meta["conclusion"] = conclusion
    path = os.path.join(folder, "meta.json")
    write_json(path, meta)
    return path


# ---------------------------------------------------------------------------------------------
# MEASURING


def read_json(path: str):
    with open(path) as f:
        return json.load(f)


def run_timed(args: List[str], **kwargs) -> float:
    """Runs a command of this repository (`python` is this interpreter) to its end, from the
    repository's root; returns its wall-clock seconds. Raises CalledProcessError on failure."""
    args = [sys.executable if a == "python" else a for a in args]
    t0 = time.time()
    subprocess.run(args, check=True, cwd=ROOT, **kwargs)
    return time.time() - t0


def rates(work: Callable[[], float], repeats: int) -> List[float]:
    """`repeats` measurements of units per second: `work()` does its work and returns how many
    units (control periods, physics steps) it did."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        units = work()
        out.append(units / (time.perf_counter() - t0))
    return out


def evaluation_episodes(cell, count: int, seed: int = 0, part: Optional[str] = None):
    """`count` episodes of the evaluation stream, as evaluate.py draws its first set."""
    from grind_mjx.control import streams

    return streams.episode_set(cell, count, "evaluation", seed, part=part)
