"""Start every process of a multi-process run on this machine, and compare runs: how a
multi-process setup is checked without a cluster (tests/test_multiprocess.py, tests/test_distributed.py).

Each process is `train.py` with its own working directory and its own XLA CPU devices, joined
through JAX's coordination service on a free localhost port (gloo on a CPU).
"""

from __future__ import annotations

import csv
import os
import re
import socket
import subprocess
import sys
from typing import List, Sequence, Tuple

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
"""The folder of train.py."""


def free_port() -> int:
    """A TCP port on localhost that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def launch(run_dir: str, processes: int, devices_per_process: int, workdir: str,
           train_args: Sequence[str] = ()) -> List[subprocess.Popen]:
    """Starts `train.py TRAIN_ARGS --run-dir RUN_DIR` `processes` times, process i in
    `workdir`/process<i> with `devices_per_process` XLA CPU devices; returns the Popen
    objects (stdout and stderr together, as text)."""
    port = free_port()
    procs = []
    for i in range(processes):
        cwd = os.path.join(workdir, f"process{i}")
        os.makedirs(cwd, exist_ok=True)
        env = {**os.environ, "PYTHONPATH": ROOT,
               "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices_per_process}"}
        cmd = [sys.executable, os.path.join(ROOT, "train.py"), *train_args, "--run-dir", run_dir]
        if processes > 1:
            cmd += ["--coordinator", f"localhost:{port}", "--num-processes", str(processes),
                    "--process-id", str(i)]
        procs.append(subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True))
    return procs


def finish(procs: Sequence[subprocess.Popen], timeout_s: float) -> List[Tuple[int, str]]:
    """Waits for each process (killing one still running after `timeout_s`); returns
    (return code, output) per process."""
    out = []
    for p in procs:
        try:
            text, _ = p.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            text, _ = p.communicate()
            text += f"\n[killed after {timeout_s:.0f} s]"
        out.append((p.returncode, text))
    return out


_LOG_ERROR = re.compile(r"^[EF]\d{4} |error", re.IGNORECASE)
"""A line of a process's output that says what failed: absl/glog's E and F lines (the
coordination service's among them) and Python's errors."""


def failure_excerpt(text: str, tail_chars: int = 1500, max_lines: int = 20) -> str:
    """What a failed process's output says about the failure: its first `max_lines` error
    lines (`_LOG_ERROR`), then its last `tail_chars` characters. An abort's stack trace fills
    the tail, and the message that says why comes before it."""
    errors = [ln for ln in text.splitlines() if _LOG_ERROR.search(ln)][:max_lines]
    return "\n".join(["error lines:", *errors, "last lines:", text[-tail_chars:]])


def validation_rows(run_dir: str) -> list:
    """The rows of a run's progress.csv, as dicts."""
    with open(os.path.join(run_dir, "progress.csv")) as f:
        return list(csv.DictReader(f))


def same_networks(run_a: str, run_b: str, step: int) -> bool:
    """Whether two runs' checkpoints of `step` (brax's normaliser, policy and value
    parameters) are equal bit for bit."""
    import jax

    from grind_mjx.training.checkpoints import RunCheckpoints  # imports JAX: only when asked

    a, b = (jax.tree_util.tree_leaves(RunCheckpoints(d, create=False).load(step))
            for d in (run_a, run_b))
    return len(a) == len(b) > 0 and all(np.array_equal(np.asarray(x), np.asarray(y))
                                        for x, y in zip(a, b))


def same_untrained_networks(run_a: str, run_b: str) -> bool:
    """Whether two runs' step-0 checkpoints (the untrained networks) are equal bit for bit."""
    return same_networks(run_a, run_b, 0)


def same_untrained_validation(run_a: str, run_b: str, rtol: float = 1e-5) -> bool:
    """Whether two runs' step-0 validation rewards agree to float rounding: one device
    evaluates a batch whole, two split it, and XLA rounds the two shapes differently."""
    a, b = (float(validation_rows(d)[0]["eval_episode_reward"]) for d in (run_a, run_b))
    return abs(a - b) <= rtol * abs(b)
