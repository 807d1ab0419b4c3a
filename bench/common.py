"""What every benchmark shares: where results go and their metadata, the machine, the "alone"
check, timing and the episode sets. (How a section of the results page is written: page.py.)

Every result is a folder `bench/results/<benchmark>/<variant>/` holding its data files and a
`meta.json`: the command, the commit (with `+dirty` when the tree had uncommitted changes),
the date, the machine (CPU model, cores, GPU) and whether it ran alone (the one-minute load
average under 0.5 when it started; `GRIND_MJX_BENCH_ALONE=0/1` overrides), and its status:
"current" (what docs/results.md shows), or "superseded", "dropped" or "concluded" (a one-off
study's result, its script removed: one line each in docs/experiments.md, with its conclusion
and, for a study, its "title"). A variant measured on code that is not in the
repository carries `"code_in_repository": false`: the pages show its command as run, not as
one to run.
"""

import argparse
import glob
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import List, Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")
STATUSES = ("current", "superseded", "dropped", "concluded")
_LOAD_AT_IMPORT = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)  # grind_mjx, however a benchmark is started


@dataclass(frozen=True)
class About:
    """What `python -m bench list` and bench/report.py read of a benchmark module (its ABOUT)."""

    title: str  # its section's heading on docs/results.md
    description: str  # one line: what it measures
    command: str  # its default command
    minutes: float  # about how long that takes on 2 CPU cores
    results: Optional[str] = None  # its folder under bench/results/ (default: the module's name)


def parser(doc: str, benchmark: str, out_file: Optional[str] = None) -> argparse.ArgumentParser:
    """A benchmark's argument parser: its docstring's first paragraph, and --out, a new variant
    folder under bench/results/<benchmark>/ by default (or its file `out_file`)."""
    default = default_dir(benchmark)
    parser_ = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser_.add_argument("--out", default=os.path.join(default, out_file) if out_file else default,
                         help=f"the result {'file' if out_file else 'folder'} (default: a new "
                              f"folder under bench/results/{benchmark}/)")
    return parser_


def default_dir(benchmark: str) -> str:
    """bench/results/<benchmark>/<date-time>/: a new variant folder for a new measurement."""
    return os.path.join(RESULTS, benchmark, time.strftime("%Y-%m-%d-%H%M"))


def latest(benchmark: str, name: str = "result.json") -> Optional[str]:
    """The file `name` of a benchmark's newest "current" result, or None."""
    found = [(r["meta"]["date"], r["files"][name]) for r in load_results()
             if r["meta"]["benchmark"] == benchmark and r["meta"]["status"] == "current"
             and name in r["files"]]
    return max(found)[1] if found else None


REQUIRED_META = ("benchmark", "variant", "command", "commit", "date", "machine", "alone",
                 "status")


def load_results(results_dir: str = RESULTS) -> List[dict]:
    """Every result: {"meta", "dir" (relative to the repository), "files": {name: path}}.
    Raises ValueError naming a folder whose meta.json lacks a required field or status."""
    out = []
    found = glob.glob(os.path.join(results_dir, "*", "*", "meta.json"))
    for meta_path in sorted(found, key=lambda p: p.split(os.sep)[-3:-1]):
        folder = os.path.dirname(meta_path)
        meta = read_json(meta_path)
        missing = [k for k in REQUIRED_META if k not in meta]
        if missing or meta["status"] not in STATUSES:
            raise ValueError(f"{os.path.relpath(meta_path, ROOT)}: missing {missing} or a "
                             f"status not in {STATUSES}")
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


def write_text(path: str, text: str) -> None:
    """Writes `text` to `path` atomically (a reader never sees half a file)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


def write_json(path: str, data) -> None:
    write_text(path, json.dumps(data, indent=1) + "\n")


def save(path: str, data) -> str:
    """Writes `data` as JSON to `path` (a folder: its result.json) and, beside it, meta.json:
    the command (sys.argv), commit, date, machine, the "alone" check and status "current"."""
    path = path if path.endswith(".json") else os.path.join(path, "result.json")
    write_json(path, data)
    folder = os.path.dirname(os.path.abspath(path))
    script = os.path.relpath(os.path.abspath(sys.argv[0]), ROOT) if sys.argv else "?"
    meta = {"benchmark": os.path.basename(os.path.dirname(folder)),
            "variant": os.path.basename(folder),
            "command": shlex.join(["python", script, *sys.argv[1:]]),
            "commit": commit(), "date": time.strftime("%Y-%m-%d %H:%M"),
            "machine": machine(), "alone": ran_alone(), "status": "current"}
    env = {k: os.environ[k] for k in ("GRIND_MJX_CACHE", "XLA_FLAGS") if k in os.environ}
    if env:
        meta["environment"] = env
    write_json(os.path.join(folder, "meta.json"), meta)
    return path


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


def evaluation_episodes(cell, count: int, seed: int = 0, part: Optional[str] = None):
    """`count` episodes of the evaluation stream, as evaluate.py draws its first set."""
    from grind_mjx.control import streams

    return streams.episode_set(cell, count, "evaluation", seed, part=part)
