"""How long the exported policy takes to act on one observation: numpy's float32 path, the
float64 reference and ONNX Runtime, each timed one call after another on this thread."""

from __future__ import annotations

import os
import time
from typing import Dict

import numpy as np

from grind_mjx import policy_io


def latency_us(policy: policy_io.NumpyPolicy, obs: np.ndarray, repeats: int = 3000,
               onnx_path: str | None = None) -> Dict:
    """Median and 99th percentile of one inference on one observation (microseconds), one
    call after another on this thread.

    The top-level figures are `NumpyPolicy.act_one` (float32, the deploy path without ONNX);
    "reference" is `NumpyPolicy.__call__` (float64); "onnxruntime" is policy.onnx in ONNX
    Runtime on one thread, when `onnx_path` is given and onnxruntime is installed (else None).
    """

    def timed(act, observations) -> Dict:
        times = np.empty(repeats)
        for i in range(repeats):
            o = observations[i % len(observations)]
            t0 = time.perf_counter()
            act(o)
            times[i] = time.perf_counter() - t0
        return {"median": float(np.median(times) * 1e6),
                "p99": float(np.percentile(times, 99) * 1e6)}

    result = {**timed(policy.act_one, obs), "repeats": repeats,
              "reference": timed(policy, obs), "onnxruntime": None}
    if onnx_path is not None and os.path.isfile(onnx_path):
        try:
            import onnxruntime
        except ImportError:
            return result
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        runner = onnxruntime.InferenceSession(onnx_path, options,
                                              providers=["CPUExecutionProvider"])
        name = runner.get_inputs()[0].name
        result["onnxruntime"] = timed(lambda o: runner.run(None, {name: o}),
                                      obs.astype(np.float32)[:, None, :])  # batches of one
    return result
