"""A run's progress: one line per evaluation, progress.csv and TensorBoard, and the first
evaluation run beside training."""

from __future__ import annotations

import csv
import os
import time
from typing import Callable, Dict

from grind_mjx.training.checkpoints import (DEPTH_CV_METRIC, DEPTH_OFF_TARGET_METRIC,
                                            validation_metrics)


class Progress:
    """One line per evaluation, progress.csv and TensorBoard events.

    Columns: the step; "reached_s", when training reached it, and "elapsed_s", when its
    evaluation was known (seconds since this process started training; the first evaluation
    runs beside training, `FirstBesideTraining`, so it is known later); the ETA and the steps/s,
    from the reached times; the validation's mean episode reward and mean |F - F_target| (N),
    overall and per workpiece; with `removal` on, the validation's depth CV and depth off
    target (`grind_mjx.training.evaluator.Evaluator.validation`), overall and the CV per
    workpiece.
    """

    FIELDS = ("step", "reached_s", "elapsed_s", "eta_s", "steps_per_s", "eval_episode_reward",
              "eval_mean_abs_force_error_n")

    def __init__(self, run_dir: str, total_steps: int, step_offset: int, episode_steps: int,
                 workpieces, log: Callable[[str], None], removal: bool = False):
        from tensorboardX import SummaryWriter

        self.total, self.offset, self.episode_steps, self.log = (total_steps, step_offset,
                                                                 episode_steps, log)
        self.start = time.time()
        self.csv_path = os.path.join(run_dir, "progress.csv")
        self.workpieces = tuple(workpieces)
        header = self.FIELDS + tuple(f"eval_{w}_mean_abs_force_error_n" for w in self.workpieces)
        if removal:
            header += (DEPTH_CV_METRIC, DEPTH_OFF_TARGET_METRIC) + tuple(
                f"eval_{w}_depth_cv" for w in self.workpieces)
        resumed = os.path.exists(self.csv_path)
        if resumed:  # keep the file's own columns (an older version's lack "reached_s")
            with open(self.csv_path, newline="") as f:
                header = tuple(next(csv.reader(f), header))
        self._csv = open(self.csv_path, "a", newline="")
        self._writer = csv.DictWriter(self._csv, header, extrasaction="ignore")
        if not resumed:
            self._writer.writeheader()
        self.tb = SummaryWriter(os.path.join(run_dir, "tensorboard"))
        self._first = None
        self.last_step = step_offset

    def record(self, step: int, evaluation: Dict[str, float], reached_unix: float) -> None:
        """Logs one evaluation (see `Evaluator`) at brax's `step` of this (resumed) training;
        `reached_unix` is when training reached `step` (time.time())."""
        step_global = self.offset + int(step)
        self.last_step = max(self.last_step, step_global)
        now, reached = time.time() - self.start, reached_unix - self.start
        if self._first is None:
            self._first = (step, reached)
        done = step - self._first[0]
        rate = done / max(reached - self._first[1], 1e-9) if done else 0.0
        eta = max(self.total - step_global, 0) / rate if rate else float("nan")
        reward, err = evaluation["episode_reward"], evaluation["mean_abs_err_n"]
        row = {"step": step_global, "reached_s": round(reached, 1), "elapsed_s": round(now, 1),
               "eta_s": round(eta, 1), "steps_per_s": round(rate, 1),
               **validation_metrics(evaluation)}  # the checkpoint's own names
        row.update({f"eval_{w}_mean_abs_force_error_n": evaluation[f"{w}/mean_abs_err_n"]
                    for w in self.workpieces})
        depth = f"  depth CV {evaluation['depth_cv']:.4f}" if "depth_cv" in evaluation else ""
        self._writer.writerow(row)
        self._csv.flush()
        for name, value in evaluation.items():
            self.tb.add_scalar(f"eval/{name}", float(value), step_global)
        self.tb.flush()
        self.log(f"step {step_global:>9,d}/{self.total:,d}  {now:6.0f}s  eta {eta:6.0f}s  "
                 f"{rate:7,.0f} steps/s  eval reward {reward:8.2f}  mean|F-Ft| {err:6.3f} N{depth}")

    def close(self):
        self._csv.close()
        self.tb.close()


class FirstBesideTraining:
    """`fn` whose first call runs on a worker thread, beside the training thread, and whose
    later calls run in line, each after the first has finished.

    A run wraps its evaluation in it. On a CPU the first evaluation compiles its rollout
    (tens of seconds cold): run in line, before brax compiles the training program, the
    two compiles followed each other; on the worker they overlap. Later evaluations run in
    line: beside training they would only queue behind its epochs on the same devices, and
    report late. The first call's exception is raised in the training thread by the next call
    or by `wait`.
    """

    def __init__(self, fn: Callable):
        from concurrent.futures import ThreadPoolExecutor

        self._fn = fn
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="grind-mjx-eval")
        self._first = None

    def __call__(self, *args) -> None:
        if self._first is None:
            self._first = self._pool.submit(self._fn, *args)
        else:
            self.wait()
            self._fn(*args)

    def wait(self) -> None:
        """Waits for the first call; raises its failure."""
        if self._first is not None:
            self._first.result()

    def close(self) -> None:
        """Waits for the first call if it is running (idempotent); raises nothing."""
        self._pool.shutdown(wait=True, cancel_futures=True)
