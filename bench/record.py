"""Where a benchmark's result goes, and the metadata every result carries.

Every result is a folder `bench/results/<benchmark>/<variant>/` holding its data files and a
`meta.json`: the command, the commit (with `+dirty` when the tree had uncommitted changes),
the date, the machine (CPU model, cores, GPU) and whether it ran alone (the one-minute load
average under 0.5 when it started; `GRIND_MJX_BENCH_ALONE=0/1` overrides), and its status:
"current" (what the docs show), "superseded" or "dropped" (kept as data, one line each in
docs/experiments.md, with its conclusion). A variant measured on code that was never committed
also carries `"code_in_repository": false`, and the experiments page shows its command as run
but not as one to run (`report.shown_command`). `python bench/report.py` reads them all.
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import time
from typing import Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")
STATUSES = ("current", "superseded", "dropped")
_LOAD_AT_IMPORT = os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def default_dir(benchmark: str) -> str:
    """bench/results/<benchmark>/<date-time>/: a new variant folder for a new measurement."""
    return os.path.join(RESULTS, benchmark, time.strftime("%Y-%m-%d-%H%M"))


def latest(benchmark: str, name: str = "result.json") -> Optional[str]:
    """The file `name` of a benchmark's newest "current" result, or None."""
    found = []
    bench_dir = os.path.join(RESULTS, benchmark)
    for variant in os.listdir(bench_dir) if os.path.isdir(bench_dir) else ():
        meta_path = os.path.join(bench_dir, variant, "meta.json")
        path = os.path.join(bench_dir, variant, name)
        if os.path.isfile(meta_path) and os.path.isfile(path):
            with open(meta_path) as f:
                meta = json.load(f)
            if meta.get("status") == "current":
                found.append((meta.get("date", ""), path))
    return max(found)[1] if found else None


def machine() -> dict:
    """The CPU model, the core count and the GPUs (nvidia-smi's names), as a results file
    records them."""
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
    flag = os.environ.get("GRIND_MJX_BENCH_ALONE")
    if flag in ("0", "1"):
        return flag == "1"
    return None if _LOAD_AT_IMPORT is None else _LOAD_AT_IMPORT < 0.5


def save(path: str, data, status: str = "current", conclusion: str = "") -> str:
    """Writes `data` as JSON to `path` atomically and the folder's meta.json beside it."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump(data, f, indent=1)
    os.replace(path + ".tmp", path)
    write_meta(folder, status, conclusion)
    return path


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
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "meta.json")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)
    return path
