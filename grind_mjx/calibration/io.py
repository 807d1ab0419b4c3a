"""Recordings on disk: MCAP (what `calibrate.py record` writes, Foxglove's schemas) or a CSV
from a cell's own logger; and cell.json, the fit's output.

An MCAP recording has three topics, each message at the robot's time:
- `/calibration/wrench_raw` (grind_mjx.WrenchInFrame): the raw wrench, sensor frame;
- `/calibration/tcp_pose` (foxglove.PoseInFrame): the measured TCP pose, world;
- `/calibration/step` (grind_mjx.CalibrationStep): the robot's time (s, exact, where the log
  time is whole nanoseconds), the phase and the commanded normal offset;
and a metadata record `grind_mjx.calibration` with the sensor frame's rotation in the TCP's,
the control period and the target force.

A CSV has a header row and one row per control period with the columns `CSV_COLUMNS` (time
s, commanded normal offset m, TCP position m, TCP orientation as a quaternion x y z w, raw
wrench N and N m in the sensor frame), and optionally `phase` (free_air, press or pass; when
absent, `infer_phases`). Its sensor axes are taken as the TCP's.
"""

from __future__ import annotations

import csv
import json
import os
from typing import Dict

import numpy as np

from grind_mjx import policy_io
from grind_mjx.calibration.record import PHASES, Recording
from grind_mjx.evaluation import mcap_log

PREFIX = "/calibration/"
TOPICS = {"wrench_raw": "grind_mjx.WrenchInFrame", "tcp_pose": "foxglove.PoseInFrame",
          "step": "grind_mjx.CalibrationStep"}
METADATA = "grind_mjx.calibration"
CSV_COLUMNS = ("time_s", "offset_m", "x_m", "y_m", "z_m", "qx", "qy", "qz", "qw", "fx_n",
               "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")
FREE_AIR_BELOW_M = -0.01
"""`infer_phases`: a commanded offset below this (m) is free air."""
PASS_WINDOW = 10
PASS_TRAVEL_M = 1e-3
"""`infer_phases`: in contact, the TCP travelling more than this across the tool within
`PASS_WINDOW` periods either side is the pass (m)."""


def messages(rec: Recording):
    """(topic, schema, log time ns, message) of each of `rec`'s periods' three topics."""
    for i, t in enumerate(rec.time_s):
        ns = int(round(float(t) * 1e9))
        yield PREFIX + "wrench_raw", TOPICS["wrench_raw"], ns, mcap_log.wrench_message(
            ns, rec.wrench[i])
        yield PREFIX + "tcp_pose", TOPICS["tcp_pose"], ns, mcap_log.pose_message(
            ns, rec.tcp_pos_m[i], rec.tcp_rot[i])
        yield PREFIX + "step", TOPICS["step"], ns, {
            "timestamp": mcap_log.stamp(ns), "time_s": float(t), "phase": rec.phase[i],
            "offset_m": float(rec.offset_m[i])}


def metadata(rec: Recording):
    """The recording's metadata record (`METADATA`)."""
    return {METADATA: {"sensor_from_tcp": json.dumps(np.asarray(rec.sensor_from_tcp).tolist()),
                       "control_period_s": repr(float(rec.control_period_s)),
                       "target_force_n": repr(float(rec.target_force_n))}}


def write_mcap(path: str, rec: Recording) -> str:
    """`rec` as an MCAP recording at `path` (written whole, then moved into place)."""
    return mcap_log.write_messages(path, messages(rec), metadata(rec))


def read(path: str, target_force_n: float = 10.0) -> Recording:
    """A recording from an MCAP file (`write_mcap`'s, or the loop's topics under
    /calibration/) or a CSV (by its extension); ValueError naming the file and what is
    missing. `target_force_n`: a CSV's target (an MCAP file carries its own)."""
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    if path.lower().endswith(".csv"):
        return read_csv(path, target_force_n)
    return read_mcap(path)


def read_mcap(path: str) -> Recording:
    log = mcap_log.read_log(path)
    missing = [PREFIX + t for t in TOPICS if PREFIX + t not in log]
    if missing:
        raise ValueError(f"{path}: missing topics {missing} (a recording has "
                         f"{[PREFIX + t for t in TOPICS]})")
    meta = mcap_log.read_metadata(path).get(METADATA)
    if meta is None:
        raise ValueError(f"{path}: no {METADATA!r} metadata record (calibrate.py record "
                         "writes it)")
    wrench, pose, step = (log[PREFIX + t] for t in TOPICS)
    lengths = {len(wrench["time_s"]), len(pose["time_s"]), len(step["time_s"])}
    if len(lengths) != 1:
        raise ValueError(f"{path}: the topics hold different numbers of messages {lengths}")
    return Recording(step["robot_time_s"], list(step["phase"]), step["offset_m"], pose["position"],
                     np.array([mcap_log.rotation_from_xyzw(q) for q in pose["orientation"]]),
                     np.concatenate([wrench["force"], wrench["torque"]], axis=1),
                     np.array(json.loads(meta["sensor_from_tcp"]), float),
                     float(meta["control_period_s"]), float(meta["target_force_n"]))


def read_csv(path: str, target_force_n: float) -> Recording:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames or []
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{path}: missing columns {missing} (a recording's CSV has "
                             f"{list(CSV_COLUMNS)}, and optionally phase)")
        rows = list(reader)
    if len(rows) < 2:
        raise ValueError(f"{path}: too short to fit from: {len(rows)} rows")
    try:
        data = {c: np.array([float(r[c]) for r in rows]) for c in CSV_COLUMNS}
    except ValueError as exc:
        raise ValueError(f"{path}: a value is not a number ({exc})")
    quats = np.stack([data[c] for c in ("qx", "qy", "qz", "qw")], axis=1)
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    rot = np.array([mcap_log.rotation_from_xyzw(q) for q in quats])
    pos = np.stack([data[c] for c in ("x_m", "y_m", "z_m")], axis=1)
    period = float(np.median(np.diff(data["time_s"])))
    if "phase" in header:
        phase = [r["phase"] for r in rows]
        bad = sorted(set(phase) - set(PHASES))
        if bad:
            raise ValueError(f"{path}: phase must be one of {list(PHASES)}, got {bad}")
    else:
        phase = infer_phases(data["offset_m"], pos, rot)
    wrench = np.stack([data[c] for c in CSV_COLUMNS[9:]], axis=1)
    return Recording(data["time_s"], phase, data["offset_m"], pos, rot, wrench, np.eye(3),
                     period, float(target_force_n))


def infer_phases(offset_m, pos, rot) -> list:
    """Each period's phase from the commanded offset and the TCP's motion (a CSV without a
    phase column): free air below `FREE_AIR_BELOW_M`; otherwise the pass where the TCP
    travels more than `PASS_TRAVEL_M` across the tool within `PASS_WINDOW` periods either
    side (the feed), else the press (at one spot, however the arm gives under the load)."""
    n = len(offset_m)
    lo = np.clip(np.arange(n) - PASS_WINDOW, 0, n - 1)
    hi = np.clip(np.arange(n) + PASS_WINDOW, 0, n - 1)
    moved = pos[hi] - pos[lo]
    along = np.einsum("ni,ni->n", moved, rot[:, :, 2])
    across = np.sqrt(np.maximum(np.einsum("ni,ni->n", moved, moved) - along ** 2, 0.0))
    return ["free_air" if o < FREE_AIR_BELOW_M else ("pass" if a > PASS_TRAVEL_M else "press")
            for o, a in zip(offset_m, across)]


def write_csv(path: str, rec: Recording) -> str:
    """`rec` as a CSV of `CSV_COLUMNS` and phase (what a cell's own logger would write)."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([*CSV_COLUMNS, "phase"])
        for i in range(len(rec.time_s)):
            q = mcap_log.quaternion_xyzw(rec.tcp_rot[i])
            writer.writerow([repr(float(v)) for v in (rec.time_s[i], rec.offset_m[i],
                                                      *rec.tcp_pos_m[i], *q, *rec.wrench[i])]
                            + [rec.phase[i]])
    return path


def write_cell(path: str, document: Dict) -> str:
    """cell.json, written whole (`policy_io.atomic_write`)."""
    policy_io.atomic_write(path, lambda f: f.write(json.dumps(document, indent=2).encode()))
    return path
