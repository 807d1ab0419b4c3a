"""Episodes as MCAP logs that Foxglove opens without setup, and back into arrays.

    write_episodes("episodes.mcap", {"curved/ppo": (trace, target_force_n), ...},
                   control_period_s, episode_steps)
    read_log("episodes.mcap") -> {"/curved/ppo/wrench_raw": {"force": (T, 3), ...}, ...}

One episode is a group of topics under its name ("/<part>/<controller>/..."), its messages
timed from the episode's start (control period k at k dt):

| topic | schema | what |
|---|---|---|
| `wrench_raw` | grind_mjx.WrenchInFrame | the sensor's reading before gravity compensation (N, N m, sensor frame) |
| `wrench` | grind_mjx.WrenchInFrame | the gravity-compensated wrench |
| `tcp_pose` | foxglove.PoseInFrame | the TCP's pose (m, quaternion x y z w, world frame) |
| `tcp_command` | foxglove.PoseInFrame | the pose commanded for the period (a deploy run's) |
| `control` | grind_mjx.ControlStep | normal force, force error, target (N) and the applied dz action |
| `stop` | foxglove.Log | why the episode ended early (a safety limit, an interrupt), if it did |
| `depth` | foxglove.Grid | with removal on, the depth ground at the end (um, FLOAT64) |

Poses and grids use Foxglove's own schema names and fields (its 3D and Plot panels read them);
a wrench has no Foxglove schema, so WrenchInFrame follows its style: `force` and `torque` are
foxglove.Vector3 objects. Messages are JSON, so every float round-trips exactly. numpy and the
`mcap` package only.
"""

from __future__ import annotations

import base64
import json
from typing import Dict, Iterable, Mapping, Optional, Tuple

import numpy as np

VECTOR3 = {"title": "foxglove.Vector3", "type": "object",
           "properties": {k: {"type": "number"} for k in "xyz"}}
TIME = {"type": "object", "title": "time",
        "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
POSE = {"title": "foxglove.Pose", "type": "object",
        "properties": {"position": VECTOR3,
                       "orientation": {"title": "foxglove.Quaternion", "type": "object",
                                       "properties": {k: {"type": "number"} for k in "xyzw"}}}}
SCHEMAS = {
    "grind_mjx.WrenchInFrame": {"timestamp": TIME, "frame_id": {"type": "string"},
                                "force": VECTOR3, "torque": VECTOR3},
    "foxglove.PoseInFrame": {"timestamp": TIME, "frame_id": {"type": "string"}, "pose": POSE},
    "grind_mjx.ControlStep": {"timestamp": TIME, **{k: {"type": "number"} for k in (
        "normal_force_n", "force_error_n", "target_force_n", "action")}},
    "grind_mjx.CalibrationStep": {"timestamp": TIME, "time_s": {"type": "number"},
                                  "phase": {"type": "string"}, "offset_m": {"type": "number"}},
    "foxglove.Log": {"timestamp": TIME, "level": {"type": "integer"},
                     "message": {"type": "string"}, "name": {"type": "string"},
                     "file": {"type": "string"}, "line": {"type": "integer"}},
    "foxglove.Grid": {"timestamp": TIME, "frame_id": {"type": "string"}, "pose": POSE,
                      "column_count": {"type": "integer"},
                      "cell_size": {"type": "object", "properties": {
                          "x": {"type": "number"}, "y": {"type": "number"}}},
                      "row_stride": {"type": "integer"}, "cell_stride": {"type": "integer"},
                      "fields": {"type": "array"},
                      "data": {"type": "string", "contentEncoding": "base64"}},
}
TOPIC_SCHEMAS = {"wrench_raw": "grind_mjx.WrenchInFrame", "wrench": "grind_mjx.WrenchInFrame",
                 "tcp_pose": "foxglove.PoseInFrame", "tcp_command": "foxglove.PoseInFrame",
                 "control": "grind_mjx.ControlStep",
                 "stop": "foxglove.Log", "depth": "foxglove.Grid"}
LOG_WARNING = 3  # foxglove.LogLevel
FLOAT64 = 8  # foxglove.NumericType


def stamp(ns: int) -> dict:
    """A foxglove time of a log time in ns."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vector(v) -> dict:
    return {k: float(x) for k, x in zip("xyz", v)}


def quaternion_xyzw(rot: np.ndarray) -> np.ndarray:
    """A rotation matrix (3, 3) as a unit quaternion (x, y, z, w), w >= 0 (Shepperd's method:
    from the largest of w and the diagonal, accurate for a tool pointing down, a half turn)."""
    diag = np.diag(rot)
    if np.trace(rot) >= diag.max():
        w = np.sqrt(1.0 + np.trace(rot)) / 2.0
        q = np.r_[np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0],
                            rot[1, 0] - rot[0, 1]]) / (4 * w), w]
    else:
        i = int(np.argmax(diag))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + rot[i, i] - rot[j, j] - rot[k, k]) * 2.0
        q = np.zeros(4)
        q[i], q[j], q[k] = s / 4, (rot[j, i] + rot[i, j]) / s, (rot[k, i] + rot[i, k]) / s
        q[3] = (rot[k, j] - rot[j, k]) / s
    return q * (1.0 if q[3] >= 0 else -1.0)


def rotation_from_xyzw(q: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def wrench_message(t: int, wrench) -> dict:
    """A grind_mjx.WrenchInFrame message at log time `t` (ns) of a wrench (6,) (N, N m),
    sensor frame."""
    return {"timestamp": stamp(t), "frame_id": "sensor", "force": _vector(wrench[:3]),
            "torque": _vector(wrench[3:])}


def pose_message(t: int, position, rot) -> dict:
    """A foxglove.PoseInFrame message at log time `t` (ns) of a pose (position (3,) m,
    rotation (3, 3)), world."""
    q = quaternion_xyzw(rot)
    return {"timestamp": stamp(t), "frame_id": "world", "pose": {
        "position": _vector(position), "orientation": {a: float(b) for a, b in zip("xyzw", q)}}}


def _messages(trace: Mapping[str, np.ndarray], dt_ns: int, target_force_n: float,
              episode_steps: int, stop_message: Optional[str] = None):
    """(topic, log time ns, message dict) for one episode's trace (`Twin.rollout`'s, or a
    deploy run's `loop.Result.trace`, whose commanded poses go to "tcp_command")."""
    for k in range(len(trace["normal_force_n"])):
        t = (k + 1) * dt_ns
        for topic in ("wrench_raw", "wrench"):
            yield topic, t, wrench_message(t, trace[topic][k])
        yield "tcp_pose", t, pose_message(t, trace["tcp_pos_m"][k], trace["tcp_rot"][k])
        if "tcp_cmd_pos_m" in trace:
            yield "tcp_command", t, pose_message(t, trace["tcp_cmd_pos_m"][k],
                                                 trace["tcp_cmd_rot"][k])
        yield "control", t, {"timestamp": stamp(t),
                             "normal_force_n": float(trace["normal_force_n"][k]),
                             "force_error_n": float(trace["force_error_n"][k]),
                             "target_force_n": float(target_force_n),
                             "action": float(trace["action"][k])}
    steps = len(trace["normal_force_n"])
    if steps < episode_steps or stop_message:
        t = steps * dt_ns
        yield "stop", t, {"timestamp": stamp(t), "level": LOG_WARNING, "name": "grind_mjx",
                          "file": "", "line": 0,
                          "message": stop_message or f"stopped after {steps} of "
                                     f"{episode_steps} control periods: the safety limit"}
    if "removal_depth_m" in trace:
        depth_um = np.ascontiguousarray(trace["removal_depth_m"], dtype="<f8") * 1e6
        origin, cell = trace["removal_origin_xy_m"], float(trace["removal_cell_m"])
        t = steps * dt_ns
        yield "depth", t, {
            "timestamp": stamp(t), "frame_id": "world",
            "pose": {"position": _vector([origin[0], origin[1], 0.0]),
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "column_count": int(depth_um.shape[1]), "cell_size": {"x": cell, "y": cell},
            "row_stride": 8 * int(depth_um.shape[1]), "cell_stride": 8,
            "fields": [{"name": "depth_um", "offset": 0, "type": FLOAT64}],
            "data": base64.b64encode(depth_um.tobytes()).decode()}


def write_episodes(path: str, episodes: Mapping[str, tuple], control_period_s: float,
                   episode_steps: int) -> str:
    """Writes each episode ({name: (`Twin.rollout` trace, its target force N[, why it
    stopped])}) under "/<name>/" to the MCAP file `path` (`write_messages`); `episode_steps`:
    an episode's full length, so that one ended early logs its stop. Returns `path`."""
    dt_ns = int(round(control_period_s * 1e9))

    def messages():
        for episode, (trace, target_force_n, *stop) in episodes.items():
            for topic, t, message in _messages(trace, dt_ns, float(target_force_n),
                                               episode_steps, *stop):
                yield f"/{episode}/{topic}", TOPIC_SCHEMAS[topic], t, message

    return write_messages(path, messages())


def write_messages(path: str, messages: Iterable[Tuple[str, str, int, dict]],
                   metadata: Optional[Mapping[str, Mapping[str, str]]] = None) -> str:
    """Writes (topic, schema name of `SCHEMAS`, log time ns, message) to the MCAP file `path`
    as JSON messages, with `metadata` records ({name: {key: str}}), written whole
    (`policy_io.atomic_write`). Returns `path`."""
    from mcap.writer import Writer

    from grind_mjx import policy_io

    def write(stream):
        writer = Writer(stream)
        writer.start(profile="", library="grind_mjx")
        schema_ids = {name: writer.register_schema(name=name, encoding="jsonschema", data=json.dumps(
            {"title": name, "type": "object", "properties": props}).encode())
            for name, props in SCHEMAS.items()}
        channels: Dict[str, int] = {}
        for topic, schema, t, message in messages:
            if topic not in channels:
                channels[topic] = writer.register_channel(
                    topic=topic, message_encoding="json", schema_id=schema_ids[schema])
            writer.add_message(channel_id=channels[topic], log_time=t, publish_time=t,
                               data=json.dumps(message).encode())
        for name, data in (metadata or {}).items():
            writer.add_metadata(name, dict(data))
        writer.finish()

    policy_io.atomic_write(path, write)
    return path


def read_metadata(path: str) -> Dict[str, Dict[str, str]]:
    """The MCAP file's metadata records {name: {key: value}}; ValueError naming the file if
    it is not readable."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    except (McapError, OSError) as exc:
        raise ValueError(f"{path}: not a readable MCAP log ({type(exc).__name__}: {exc})")


def read_log(path: str) -> Dict[str, Dict[str, np.ndarray]]:
    """An MCAP file of `write_episodes` as arrays: {topic: {"time_s": (T,), and per schema
    "force"/"torque" (T, 3), "position" (T, 3)/"orientation" (T, 4) (x y z w), the
    ControlStep's fields (T,), "message" (a list of str), "depth_um" (Gy, Gx)}}.
    Raises ValueError naming the file if it is not an MCAP log of this kind."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    rows: Dict[str, list] = {}
    try:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                rows.setdefault(channel.topic, []).append(
                    (schema.name, message.log_time, json.loads(message.data)))
    except (McapError, OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable MCAP log ({type(exc).__name__}: {exc})")
    return {topic: _arrays(messages) for topic, messages in rows.items()}


def _arrays(messages) -> Dict[str, np.ndarray]:
    schema = messages[0][0]
    out = {"time_s": np.array([t for _, t, _ in messages]) / 1e9}
    body = [m for _, _, m in messages]
    if schema == "grind_mjx.WrenchInFrame":
        for key in ("force", "torque"):
            out[key] = np.array([[m[key][a] for a in "xyz"] for m in body])
    elif schema == "foxglove.PoseInFrame":
        out["position"] = np.array([[m["pose"]["position"][a] for a in "xyz"] for m in body])
        out["orientation"] = np.array([[m["pose"]["orientation"][a] for a in "xyzw"]
                                       for m in body])
    elif schema == "grind_mjx.ControlStep":
        for key in SCHEMAS[schema]:
            if key != "timestamp":
                out[key] = np.array([m[key] for m in body])
    elif schema == "foxglove.Log":
        out["message"] = [m["message"] for m in body]
    elif schema == "grind_mjx.CalibrationStep":
        out["phase"] = [m["phase"] for m in body]
        out["offset_m"] = np.array([m["offset_m"] for m in body])
        out["robot_time_s"] = np.array([m["time_s"] for m in body])
    elif schema == "foxglove.Grid":
        grid = body[-1]
        flat = np.frombuffer(base64.b64decode(grid["data"]), dtype="<f8")
        out["depth_um"] = flat.reshape(-1, grid["column_count"])
    return out
