"""Several processes, one run, checked on one machine: 2 processes x 1 CPU device (gloo).

    python bench/experiments/multiprocess.py [--out bench/results/multiprocess.json] [--timeout 600]

Runs train.py as a user would (a short planar run: the smoke preset, 2 epochs):
  1. one process with 2 XLA CPU devices (the reference);
  2. two processes with 1 device each, twice, on localhost;
  3. two processes again, with process 1 killed (SIGKILL) once training is under way.
and checks that
  * the untrained networks (the step-0 checkpoint) are the same in both topologies, bit for
    bit (brax initialises them from the seed alone), their validation agrees to float
    rounding (one device evaluates the batch whole, two split it), and the trained one's mean force
    error agrees within `--tolerance-n`: the processes roll out other episodes than the
    1-process run (their keys are folded with the process index), so only statistics agree;
  * the two 2-process runs export bit-identical policies (fixed seed and process count);
  * only process 0 wrote: one run directory, and nothing in process 1's working directory;
  * the killed run: process 0 exits non-zero with an error, within `--kill-timeout` s.
It exits 1 if any check fails. It is a benchmark, not a test: the four training runs take
about 10-15 minutes on 2 cores, more than the test suite's whole budget.
"""

from __future__ import annotations

import argparse
from typing import Dict, List
import json
import os
import platform
import signal
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # bench/
import common  # noqa: E402  (bench/common.py; puts the repository on the path)

ROOT = common.ROOT

from grind_mjx.training.launch import (finish, launch, same_untrained_networks,  # noqa: E402
                                      same_untrained_validation, validation_rows)
from common import read, table, each  # noqa: E402

TITLE = "Several processes, one run"
DESCRIPTION = ("two processes x one CPU device train one run (gloo): same networks, same result, clean "
               "exit")
COMMAND = "python bench/experiments/multiprocess.py"
MINUTES = 10
SMALL_RUN = ["--preset", "smoke", "--ppo.num_timesteps", "56320", "--ppo.num_evals", "3",
             "--no-plots"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", help="the result file (default: a new folder under bench/results/multiprocess/)",
                        default=os.path.join(common.default_dir("multiprocess"), "result.json"))
    parser.add_argument("--timeout", type=float, default=900, help="per training run (s)")
    parser.add_argument("--kill-timeout", type=float, default=120,
                        help="how long process 0 may take to exit after process 1 is killed")
    parser.add_argument("--tolerance-n", type=float, default=0.3,
                        help="allowed difference of the trained validation error (N)")
    args = parser.parse_args(argv)
    work = tempfile.mkdtemp(prefix="grind_mjx_multiprocess_")
    os.environ.setdefault("GRIND_MJX_CACHE", os.path.join(work, "cache"))
    checks, timings = {}, {}

    def train(name, processes, devices):
        t0 = time.time()
        run_dir = os.path.join(work, name, "run")
        results = finish(launch(run_dir, processes, devices, os.path.join(work, name), SMALL_RUN),
                         args.timeout)
        timings[name] = round(time.time() - t0, 1)
        for i, (rc, text) in enumerate(results):
            if rc != 0:
                print(f"{name}: process {i} failed (exit {rc}):\n{text[-3000:]}")
                sys.exit(1)
        print(f"{name}: {processes} process(es) x {devices} device(s), {timings[name]:.0f} s",
              flush=True)
        return run_dir

    one = train("one_process", 1, 2)
    two_a = train("two_processes_a", 2, 1)
    two_b = train("two_processes_b", 2, 1)

    rows_one, rows_two = validation_rows(one), validation_rows(two_a)
    checks["same_untrained_networks"] = same_untrained_networks(one, two_a)
    checks["same_untrained_validation"] = same_untrained_validation(one, two_a)
    err_one = float(rows_one[-1]["eval_mean_abs_force_error_n"])
    err_two = float(rows_two[-1]["eval_mean_abs_force_error_n"])
    checks["trained_error_within_tolerance"] = abs(err_one - err_two) <= args.tolerance_n
    a, b = np.load(os.path.join(two_a, "policy.npz")), np.load(os.path.join(two_b, "policy.npz"))
    checks["two_process_exports_bit_identical"] = (
        sorted(a.files) == sorted(b.files) and all(np.array_equal(a[k], b[k]) for k in a.files))
    wrote = sorted(os.listdir(os.path.join(work, "two_processes_a")))
    checks["only_process_0_wrote"] = (
        wrote == ["process0", "process1", "run"]
        and not os.listdir(os.path.join(work, "two_processes_a", "process1"))
        and not os.listdir(os.path.join(work, "two_processes_a", "process0")))

    # A killed worker: process 0 must stop with an error, not wait for it forever.
    kill_dir = os.path.join(work, "killed", "run")
    procs = launch(kill_dir, 2, 1, os.path.join(work, "killed"), SMALL_RUN)
    deadline = time.time() + args.timeout
    while time.time() < deadline and not (
            os.path.exists(os.path.join(kill_dir, "progress.csv"))
            and len(validation_rows(kill_dir)) >= 1):
        time.sleep(2)
    procs[1].send_signal(signal.SIGKILL)
    t_kill = time.time()
    (rc0, text0), _ = finish(procs, args.kill_timeout)
    exit_s = time.time() - t_kill
    last_lines = [ln for ln in text0.strip().splitlines() if ln.strip()][-3:]
    checks["killed_worker_ends_process_0_with_an_error"] = (
        rc0 not in (0, None) and exit_s <= args.kill_timeout
        and "[killed by the benchmark" not in text0)

    result = {"date": time.strftime("%Y-%m-%d"), "machine": platform.platform(),
              "cpus": os.cpu_count(), "checks": checks, "wall_s": timings,
              "validation_error_n": {"one_process_2_devices": err_one,
                                     "two_processes_1_device": err_two},
              "step0_validation_reward": {"one_process": rows_one[0]["eval_episode_reward"],
                                          "two_processes": rows_two[0]["eval_episode_reward"]},
              "killed": {"process0_exit_code": rc0, "exit_after_kill_s": round(exit_s, 1),
                         "process0_last_lines": last_lines}}
    print(json.dumps(result, indent=1))
    common.save(args.out, result)
    return 0 if all(checks.values()) else 1



# ---------------------------------------------------------------------------------------------
# THE RESULTS PAGE


def render(results: List[dict]) -> List[str]:
    return each(results, lambda r: table(
        ["check", "passed"], [[k.replace("_", " "), "yes" if v else "NO"]
                              for k, v in read(r, "result.json")["checks"].items()]))


if __name__ == "__main__":
    sys.exit(main())
