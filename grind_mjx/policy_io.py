"""Exported policies: write and read `policy.npz` + `policy.json`, and run them in numpy.

No JAX here: this is what a robot stack (or `evaluate.py`) loads. The deterministic action is

    x = clip((obs - mean) / std) if normalised;  h = relu(W_i h + b_i) for each hidden layer;
    loc = (W_out h + b_out)[:action_size];  action = tanh(loc)

i.e. brax's tanh-normal policy at its mode (the softplus scale is not needed to act).
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Dict, Tuple

import numpy as np

FORMAT = "grind_mjx.policy/1"


class PolicyFileError(ValueError):
    """A policy file is missing, unreadable or inconsistent; the message says which."""


class NumpyPolicy:
    """The exported MLP policy in numpy.

    Attributes:
      weights, biases: per layer, (in, out) and (out,) arrays (hidden layers then output).
      obs_mean, obs_std: (obs,) normaliser statistics, or None when not normalised.
      meta: the policy.json content (sizes, scaling, env config, versions).
    """

    def __init__(self, weights, biases, obs_mean, obs_std, meta: Dict[str, Any]):
        self.weights = [np.asarray(w, np.float64) for w in weights]
        self.biases = [np.asarray(b, np.float64) for b in biases]
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, np.float64)
        self.obs_std = None if obs_std is None else np.asarray(obs_std, np.float64)
        self.meta = meta
        self.action_size = int(meta["action_size"])
        self.observation_size = int(meta["observation_size"])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action(s): obs (..., obs_size) -> (..., action_size) in [-1, 1]."""
        x = np.asarray(obs, np.float64)
        if self.obs_mean is not None:
            x = (x - self.obs_mean) / self.obs_std
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            x = np.maximum(x @ w + b, 0.0)
        out = x @ self.weights[-1] + self.biases[-1]
        return np.tanh(out[..., :self.action_size])


def save(directory: str, weights, biases, obs_mean, obs_std, meta: Dict[str, Any]) -> Tuple[str, str]:
    """Writes policy.npz and policy.json atomically (temporary file + rename)."""
    arrays = {f"w{i}": np.asarray(w, np.float32) for i, w in enumerate(weights)}
    arrays.update({f"b{i}": np.asarray(b, np.float32) for i, b in enumerate(biases)})
    if obs_mean is not None:
        arrays["obs_mean"] = np.asarray(obs_mean, np.float32)
        arrays["obs_std"] = np.asarray(obs_std, np.float32)
    meta = {**meta, "format": FORMAT, "num_layers": len(weights),
            "layer_sizes": [int(np.shape(weights[0])[0])] + [int(np.shape(w)[1]) for w in weights],
            "normalize_observations": obs_mean is not None}
    npz_path = os.path.join(directory, "policy.npz")
    json_path = os.path.join(directory, "policy.json")
    _atomic_write(npz_path, lambda f: np.savez(f, **arrays))
    _atomic_write(json_path, lambda f: f.write(json.dumps(meta, indent=2).encode()))
    return npz_path, json_path


def load(npz_path: str) -> NumpyPolicy:
    """Reads policy.npz and the policy.json beside it; raises PolicyFileError on any mismatch."""
    json_path = os.path.join(os.path.dirname(os.path.abspath(npz_path)), "policy.json")
    if not os.path.isfile(npz_path):
        raise PolicyFileError(f"--policy: no such file {npz_path!r}")
    if not os.path.isfile(json_path):
        raise PolicyFileError(f"--policy: {json_path!r} (the policy's metadata) is missing")
    try:
        with open(json_path) as f:
            meta = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise PolicyFileError(f"--policy: {json_path!r} is not valid JSON ({exc})") from None
    if meta.get("format") != FORMAT:
        raise PolicyFileError(f"--policy: {json_path!r} is not a grind_mjx policy "
                              f"(format {meta.get('format')!r}, expected {FORMAT!r})")
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any unreadable archive is the same user error
        raise PolicyFileError(f"--policy: {npz_path!r} is not a readable .npz archive ({exc})")
    sizes = meta["layer_sizes"]
    weights, biases = [], []
    for i in range(meta["num_layers"]):
        w, b = arrays.get(f"w{i}"), arrays.get(f"b{i}")
        if w is None or b is None:
            raise PolicyFileError(f"--policy: {npz_path!r} lacks layer {i} (w{i}/b{i})")
        if w.shape != (sizes[i], sizes[i + 1]) or b.shape != (sizes[i + 1],):
            raise PolicyFileError(
                f"--policy: layer {i} has shapes w{w.shape} b{b.shape}, but policy.json says "
                f"({sizes[i]}, {sizes[i + 1]}) and ({sizes[i + 1]},)")
        weights.append(w)
        biases.append(b)
    if sizes[0] != meta["observation_size"] or sizes[-1] != 2 * meta["action_size"]:
        raise PolicyFileError("--policy: layer sizes do not match observation_size and "
                              "2 x action_size in policy.json")
    mean = std = None
    if meta["normalize_observations"]:
        mean, std = arrays.get("obs_mean"), arrays.get("obs_std")
        if mean is None or std is None or mean.shape != (sizes[0],) or std.shape != (sizes[0],):
            raise PolicyFileError(f"--policy: normaliser statistics missing or not of shape "
                                  f"({sizes[0]},)")
    return NumpyPolicy(weights, biases, mean, std, meta)


def _atomic_write(path: str, write) -> None:
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp_", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; a policy is meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
