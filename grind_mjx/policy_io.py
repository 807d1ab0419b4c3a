"""Exported policies: write and read `policy.npz` + `policy.json`, run them in numpy, and write
the same network as `policy.onnx` (for ONNX Runtime, TensorRT or a robot's inference stack).

No JAX here: this is what a robot stack (or `evaluate.py`) loads. The deterministic action is

    x = clip((obs - mean) / std) if normalised;  h = relu(W_i h + b_i) for each hidden layer;
    loc = (W_out h + b_out)[:action_size];  action = tanh(loc)

i.e. brax's tanh-normal policy at its mode (the softplus scale is not needed to act).
"""

from __future__ import annotations

import json
import os
import shutil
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
      directory: the folder it was loaded from (relative paths in `meta` are relative to
        it), or None.
    """

    def __init__(self, weights, biases, obs_mean, obs_std, meta: Dict[str, Any]):
        self.weights = [np.asarray(w, np.float64) for w in weights]
        self.biases = [np.asarray(b, np.float64) for b in biases]
        self.obs_mean = None if obs_mean is None else np.asarray(obs_mean, np.float64)
        self.obs_std = None if obs_std is None else np.asarray(obs_std, np.float64)
        self.meta = meta
        self.action_size = int(meta["action_size"])
        self.observation_size = int(meta["observation_size"])
        self.directory = None
        self._fast = None  # act_one's float32 layers and buffers, built on first use

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action(s): obs (..., obs_size) -> (..., action_size) in [-1, 1]."""
        x = np.asarray(obs, np.float64)
        if self.obs_mean is not None:
            x = (x - self.obs_mean) / self.obs_std
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            x = np.maximum(x @ w + b, 0.0)
        out = x @ self.weights[-1] + self.biases[-1]
        return np.tanh(out[..., :self.action_size])

    def act_one(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (action_size,) float64 of one observation (obs_size,): a
        robot's control loop. The same network as `__call__` in float32 (the precision it
        was trained in; within 1e-5 of it), arranged so that one call costs the matrix
        products and little else: the normaliser folded into the first layer, each layer's
        bias into its weights (a last input fixed at 1), and every intermediate written into
        buffers allocated once. Not thread-safe (the buffers are shared)."""
        if self._fast is None:
            self._fast = _FastLayers(self)
        fast = self._fast
        fast.obs[:] = obs
        for weights, inputs, out in zip(fast.weights, fast.inputs, fast.outputs):
            np.dot(inputs, weights, out=out)
            np.maximum(out, fast.zero, out=out)
        return np.tanh(np.dot(fast.inputs[-1], fast.last), dtype=np.float64)


class _FastLayers:
    """`act_one`'s float32 arrays, built once.

    weights: per hidden layer, (in + 1, out): W over b, so that [x, 1] W' = x W + b; the
    first layer's with the normaliser folded in ((x - m) / s W + b = x (W / s) + (b - (m / s)
    W)). last: the output layer's (in + 1, action_size), cut to the action's mean (loc).
    inputs: per layer, its input buffer [x, 1] (in + 1,); obs: the first one's x, where the
    observation is written; outputs: per hidden layer, the next layer's x, where its products
    go.
    """

    def __init__(self, policy: NumpyPolicy):
        weights = [w.copy() for w in policy.weights]
        biases = [b.copy() for b in policy.biases]
        if policy.obs_mean is not None:
            biases[0] = biases[0] - (policy.obs_mean / policy.obs_std) @ weights[0]
            weights[0] = weights[0] / policy.obs_std[:, None]
        weights[-1] = weights[-1][:, :policy.action_size]
        biases[-1] = biases[-1][:policy.action_size]
        stacked = [np.ascontiguousarray(np.vstack([w, b[None]]), np.float32)
                   for w, b in zip(weights, biases)]
        self.weights, self.last = stacked[:-1], stacked[-1]
        self.inputs = [np.ones(w.shape[0], np.float32) for w in stacked]  # the 1 stays last
        self.obs = self.inputs[0][:-1]
        self.outputs = [b[:-1] for b in self.inputs[1:]]
        self.zero = np.float32(0.0)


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
    atomic_write(npz_path, lambda f: np.savez(f, **arrays))
    atomic_write(json_path, lambda f: f.write(json.dumps(meta, indent=2).encode()))
    return npz_path, json_path


ONNX_OPSET = 17
ONNX_INPUT, ONNX_OUTPUT = "observation", "action"


def save_onnx(policy: NumpyPolicy, path: str) -> str:
    """Writes the policy's deterministic action as an ONNX graph (atomically).

    Input "observation": (batch, observation_size) float32, laid out as policy.json's
    `observation.layout`; output "action": (batch, action_size) float32 in [-1, 1], with
    dz = action * dz_max_m. The graph is exactly `NumpyPolicy.__call__` (normalise, ReLU
    layers, the first action_size outputs, tanh) in float32. The model's metadata_props hold
    the observation layout, the scaling and the action's meaning as JSON strings.
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    f32 = np.float32
    inits, nodes = [], []
    x = ONNX_INPUT
    if policy.obs_mean is not None:
        inits += [numpy_helper.from_array(policy.obs_mean.astype(f32), "obs_mean"),
                  numpy_helper.from_array(policy.obs_std.astype(f32), "obs_std")]
        nodes += [helper.make_node("Sub", [x, "obs_mean"], ["centred"]),
                  helper.make_node("Div", ["centred", "obs_std"], ["normalised"])]
        x = "normalised"
    last = len(policy.weights) - 1
    for i, (w, b) in enumerate(zip(policy.weights, policy.biases)):
        inits += [numpy_helper.from_array(w.astype(f32), f"w{i}"),
                  numpy_helper.from_array(b.astype(f32), f"b{i}")]
        nodes += [helper.make_node("MatMul", [x, f"w{i}"], [f"mm{i}"]),
                  helper.make_node("Add", [f"mm{i}", f"b{i}"], [f"z{i}"])]
        x = f"z{i}"
        if i < last:
            nodes.append(helper.make_node("Relu", [x], [f"h{i}"]))
            x = f"h{i}"
    # brax's head outputs (loc, scale) per action; the mode of the tanh-normal is tanh(loc).
    inits += [numpy_helper.from_array(np.array([0], np.int64), "loc_start"),
              numpy_helper.from_array(np.array([policy.action_size], np.int64), "loc_end"),
              numpy_helper.from_array(np.array([1], np.int64), "loc_axis")]
    nodes += [helper.make_node("Slice", [x, "loc_start", "loc_end", "loc_axis"], ["loc"]),
              helper.make_node("Tanh", ["loc"], [ONNX_OUTPUT])]
    graph = helper.make_graph(
        nodes, "grind_mjx_policy",
        [helper.make_tensor_value_info(ONNX_INPUT, TensorProto.FLOAT,
                                       ["batch", policy.observation_size])],
        [helper.make_tensor_value_info(ONNX_OUTPUT, TensorProto.FLOAT,
                                       ["batch", policy.action_size])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
                              producer_name="grind_mjx")
    meta = policy.meta
    for key in ("observation", "action"):
        entry = model.metadata_props.add()
        entry.key, entry.value = key, json.dumps(meta[key])
    entry = model.metadata_props.add()
    entry.key, entry.value = "format", meta.get("format", FORMAT)
    onnx.checker.check_model(model)
    atomic_write(path, lambda f: f.write(model.SerializeToString()))
    return path


def load(npz_path: str, flag: str = "--policy") -> NumpyPolicy:
    """Reads policy.npz and the policy.json beside it; raises PolicyFileError on any mismatch,
    its message starting with `flag` (the command-line option that named the file)."""
    json_path = os.path.join(os.path.dirname(os.path.abspath(npz_path)), "policy.json")
    if not os.path.isfile(npz_path):
        raise PolicyFileError(f"{flag}: no such file {npz_path!r}")
    if not os.path.isfile(json_path):
        raise PolicyFileError(f"{flag}: {json_path!r} (the policy's metadata) is missing")
    try:
        with open(json_path) as f:
            meta = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise PolicyFileError(f"{flag}: {json_path!r} is not valid JSON ({exc})") from None
    if meta.get("format") != FORMAT:
        raise PolicyFileError(f"{flag}: {json_path!r} is not a grind_mjx policy "
                              f"(format {meta.get('format')!r}, expected {FORMAT!r})")
    try:
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any unreadable archive is the same user error
        raise PolicyFileError(f"{flag}: {npz_path!r} is not a readable .npz archive ({exc})")
    sizes = meta["layer_sizes"]
    weights, biases = [], []
    for i in range(meta["num_layers"]):
        w, b = arrays.get(f"w{i}"), arrays.get(f"b{i}")
        if w is None or b is None:
            raise PolicyFileError(f"{flag}: {npz_path!r} lacks layer {i} (w{i}/b{i})")
        if w.shape != (sizes[i], sizes[i + 1]) or b.shape != (sizes[i + 1],):
            raise PolicyFileError(
                f"{flag}: layer {i} has shapes w{w.shape} b{b.shape}, but policy.json says "
                f"({sizes[i]}, {sizes[i + 1]}) and ({sizes[i + 1]},)")
        weights.append(w)
        biases.append(b)
    if sizes[0] != meta["observation_size"] or sizes[-1] != 2 * meta["action_size"]:
        raise PolicyFileError(f"{flag}: layer sizes do not match observation_size and "
                              "2 x action_size in policy.json")
    mean = std = None
    if meta["normalize_observations"]:
        mean, std = arrays.get("obs_mean"), arrays.get("obs_std")
        if mean is None or std is None or mean.shape != (sizes[0],) or std.shape != (sizes[0],):
            raise PolicyFileError(f"{flag}: normaliser statistics missing or not of shape "
                                  f"({sizes[0]},)")
    policy = NumpyPolicy(weights, biases, mean, std, meta)
    policy.directory = os.path.dirname(os.path.abspath(npz_path))
    return policy


def atomic_write(path: str, write) -> None:
    """Writes a file through `write(binary file)` into a temporary file beside it, then renames
    it over `path`: a reader (or a killed writer) never sees a half-written file."""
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


def atomic_directory(out_dir: str, fill, prefix: str = ".tmp_"):
    """Fills a temporary directory beside `out_dir` through `fill(path)`, then puts it in
    `out_dir`'s place (replacing what was there): a run that fails or is killed leaves the
    old `out_dir` whole and no half-written one. Returns `fill`'s result."""
    parent = os.path.dirname(os.path.abspath(out_dir)) or "."
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=prefix, dir=parent)
    try:
        result = fill(tmp)
        if os.path.exists(out_dir):
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return result
