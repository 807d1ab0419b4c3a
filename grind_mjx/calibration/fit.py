"""The cell's parameters fitted from a recorded pass (`record.Recording`): least squares on
numpy, each estimate with its standard error.

- The tool and the sensor's bias from the free-air holds: each force reading is
  f = m w + b + r t, w = -R^T g the weight of a unit mass in the sensor frame, b the bias, r
  its drift, t the robot's time; each torque is c x (m w) + b_T + r_T t. Linear in (m, b, r)
  and in (m c, b_T, r_T).
- The noise from the holds' first differences: the bias, its drift and any slow settling
  cancel, and a difference of two independent draws has twice their variance.
- The delay from the press: the compensated force along the part's normal follows the commanded
  offset within a period (the arm's joint interpolation), so F_t = a s_(t-d) + F_0 fits best
  at the sensor's delay d.
- The stiffness from the press's slow parts (its ramps and the settled ends of its steps):
  the force along the part's normal (the pressing force's mean direction) against the
  measured TCP's depth along it d periods before, halfway through that period, and its rate
  (the mount's damping): F_t = k x + c v + F_0. The measured TCP includes the arm's own
  deflection, so k is the contact's.
"""

from __future__ import annotations

from typing import Dict, List, NamedTuple, Tuple

import numpy as np

from grind_mjx.calibration.record import Recording
from grind_mjx.control.sensing import GRAVITY_M_PER_S2
from grind_mjx.task.config import MAX_SENSOR_DELAY_STEPS

SETTLE_PERIODS = 15
"""The first periods of each free-air hold, left out while the arm settles."""
MIN_FREE_AIR_POSES = 3
MIN_HOLD_PERIODS = 20
MIN_PRESS_PERIODS = 60
STEADY_STEP_M = 1e-4
"""A commanded offset that moves more than this in a period is a step (m), ..."""
TRANSIENT_PERIODS = 3
"""... whose periods up to this many after it the stiffness leaves out."""
REVERSED = ("the wrench's sign is reversed (the loop reads the force the flange exerts on "
            "the tool; for a UR arm, calibrate.py record --ur-force-sign 1)")
CONTACT_FRACTION = 0.2
"""Press periods whose force is below this fraction of the target are left out (the contact's
onset is not linear)."""


class Fitted(NamedTuple):
    """Point estimates, and their standard errors in `uncertainty` (same keys)."""

    values: Dict[str, object]
    uncertainty: Dict[str, object]
    residual: Dict[str, float]
    """The fits' RMS residuals: "free_air_force_n", "press_force_n"."""


def _runs(mask: np.ndarray, rot: np.ndarray) -> List[np.ndarray]:
    """Index arrays of the contiguous runs of `mask` whose orientation stays the same: the
    holds."""
    runs, current = [], []
    for i in np.flatnonzero(mask):
        if current and (i != current[-1] + 1 or np.abs(rot[i] - rot[current[-1]]).max() > 1e-3):
            runs.append(np.array(current))
            current = []
        current.append(i)
    if current:
        runs.append(np.array(current))
    return runs


def _lstsq(a: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray, float]:
    """(solution, its standard errors, RMS residual) of a @ x = y."""
    x, *_ = np.linalg.lstsq(a, y, rcond=None)
    residual = y - a @ x
    dof = max(len(y) - a.shape[1], 1)
    variance = float(residual @ residual) / dof
    cov = variance * np.linalg.pinv(a.T @ a)
    return x, np.sqrt(np.diag(cov)), float(np.sqrt(np.mean(residual ** 2)))


def _hat(v: np.ndarray) -> np.ndarray:
    """(N, 3, 3): v x . as a matrix, per row."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1), np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], -2)


def check(rec: Recording, source: str) -> List[np.ndarray]:
    """The settled free-air holds' indices; ValueError naming `source` when the recording is
    too short or lacks a phase to fit from."""
    phase = np.asarray(rec.phase)
    holds = [run[SETTLE_PERIODS:] for run in _runs(phase == "free_air", rec.tcp_rot)]
    holds = [h for h in holds if len(h) >= MIN_HOLD_PERIODS]
    gravity = {tuple(np.round(rec.tcp_rot[h[0]][2], 2)) for h in holds}  # world z in the tool
    if len(gravity) < MIN_FREE_AIR_POSES:
        raise ValueError(f"{source}: too short to fit from: {len(gravity)} free-air "
                         f"orientation(s) held {MIN_HOLD_PERIODS + SETTLE_PERIODS} periods or "
                         f"more, the tool's mass and centre of mass need {MIN_FREE_AIR_POSES}")
    if int(np.sum(phase == "press")) < MIN_PRESS_PERIODS:
        raise ValueError(f"{source}: too short to fit from: {int(np.sum(phase == 'press'))} "
                         f"press periods, the stiffness and the delay need "
                         f"{MIN_PRESS_PERIODS}")
    return holds


def fit(rec: Recording, source: str = "the recording") -> Fitted:
    """Fits the tool, the sensor and the contact from `rec` (the module's docstring)."""
    holds = check(rec, source)
    idx = np.concatenate(holds)
    site_rot = rec.tcp_rot @ rec.sensor_from_tcp
    g = np.array([0.0, 0.0, -GRAVITY_M_PER_S2])
    unit_weight = -np.einsum("nji,j->ni", site_rot, g)  # -R^T g per period, (N, 3)
    t = rec.time_s
    eye = np.eye(3)

    # forces: unknowns (m, b (3), r (3)); rows per period and component
    w, tt = unit_weight[idx], t[idx]
    a = np.concatenate([w.reshape(-1, 1), np.tile(eye, (len(idx), 1)),
                        (tt[:, None, None] * eye).reshape(-1, 3)], axis=1)
    x, se, force_rms = _lstsq(a, rec.wrench[idx, :3].reshape(-1))
    mass, bias_f, drift_f = x[0], x[1:4], x[4:7]
    if mass <= 0:
        raise ValueError(f"{source}: the free-air holds give the tool a mass of {mass:.3f} kg: "
                         f"{REVERSED}")
    # torques: unknowns (p = m c (3), b_T (3), r_T (3)); c x (m w) = -[w]x p
    a_t = np.concatenate([-_hat(w).reshape(-1, 3), np.tile(eye, (len(idx), 1)),
                          (tt[:, None, None] * eye).reshape(-1, 3)], axis=1)
    y, se_t, _ = _lstsq(a_t, rec.wrench[idx, 3:].reshape(-1))
    com = y[:3] / mass
    com_se = np.sqrt(se_t[:3] ** 2 / mass ** 2 + (y[:3] * se[0] / mass ** 2) ** 2)

    diffs = np.concatenate([np.diff(rec.wrench[h, :3], axis=0) for h in holds])
    noise = float(np.sqrt(np.mean(diffs ** 2) / 2.0))

    stiffness, stiffness_se, delay, press_rms, margin = _press_fit(
        rec, site_rot, unit_weight, mass, bias_f, drift_f, source)
    values = {"stiffness_n_per_m": stiffness, "sensor_delay_steps": delay,
              "sensor_noise_std_n": noise,
              "sensor_bias_n": [*map(float, bias_f), *map(float, y[3:6])],
              "sensor_drift_n_per_s": float(np.abs(drift_f).max()),
              "sensor_drift_components_n_per_s": [*map(float, drift_f), *map(float, y[6:9])],
              "tool_mass_kg": float(mass), "tool_com_m": [*map(float, com)]}
    uncertainty = {"stiffness_n_per_m": stiffness_se,
                   "sensor_delay_steps": f"next best fits {margin:.2f}x worse",
                   "sensor_noise_std_n": noise / np.sqrt(2.0 * diffs.size),
                   "sensor_bias_n": [*map(float, se[1:4]), *map(float, se_t[3:6])],
                   "sensor_drift_n_per_s": float(se[4:7].max()),
                   "tool_mass_kg": float(se[0]), "tool_com_m": [*map(float, com_se)]}
    return Fitted(values, uncertainty, {"free_air_force_n": force_rms,
                                        "press_force_n": press_rms})


def _press_fit(rec, site_rot, unit_weight, mass, bias_f, drift_f, source):
    """(k N/m, its standard error, delay, RMS residual, how much worse the next delay fits),
    as the module's docstring says."""
    press = np.flatnonzero(np.asarray(rec.phase) == "press")
    t = rec.time_s[press]
    force = rec.wrench[press, :3] - mass * unit_weight[press] - bias_f - drift_f * t[:, None]
    force_world = np.einsum("nij,nj->ni", site_rot[press], force)
    # The part's normal, into it: the pressing force's mean direction (friction acts across
    # it). On a part that slopes under the tool, the force and the depth along the normal
    # give the part's own stiffness, where along the tool they would give k cos^2(slope).
    loaded = force_world[force_world @ rec.tcp_rot[press][:, :, 2].mean(axis=0) > 0]
    into_part = loaded.mean(axis=0) if len(loaded) else rec.tcp_rot[press][0][:, 2]
    into_part = into_part / np.linalg.norm(into_part)
    normal_force = force_world @ into_part
    commanded = rec.offset_m[press]
    depth = rec.tcp_pos_m[press] @ into_part
    rate = np.gradient(depth, rec.control_period_s)
    target = rec.target_force_n

    def rows_for(d):
        rows = np.arange(d + 1, len(press))
        return rows[(normal_force[rows] > CONTACT_FRACTION * target)
                    & (press[rows] - press[rows - d] == d)]  # the same run of the phase

    fits = []
    for d in range(MAX_SENSOR_DELAY_STEPS + 1):
        rows = rows_for(d)
        if len(rows) >= MIN_PRESS_PERIODS // 2:
            a = np.stack([commanded[rows - d], np.ones(len(rows))], axis=1)
            fits.append((_lstsq(a, normal_force[rows])[2], d))
    if not fits:
        raise ValueError(f"{source}: too short to fit from: the press never reached "
                         f"{CONTACT_FRACTION} x the target force ({target} N) along the tool")
    fits.sort()
    delay = fits[0][1]
    # The stiffness where the press moves slowly: a commanded step's first periods are the
    # mount's and the arm's transients; and a period's mean force meets the depth halfway
    # through the period.
    rows = rows_for(delay)
    rows = rows[rows - delay - TRANSIENT_PERIODS >= 0]
    jumps = np.abs(np.diff(commanded, prepend=commanded[0])) > STEADY_STEP_M
    steady = np.array([not jumps[r - delay - TRANSIENT_PERIODS:r - delay + 1].any()
                       for r in rows], dtype=bool)
    rows = rows[steady]
    if len(rows) < MIN_PRESS_PERIODS // 2:
        raise ValueError(f"{source}: too short to fit from: {len(rows)} steady press periods "
                         f"in contact, the stiffness needs {MIN_PRESS_PERIODS // 2}")
    mid_depth = 0.5 * (depth[rows - delay] + depth[rows - delay - 1])
    a = np.stack([mid_depth, rate[rows - delay], np.ones(len(rows))], axis=1)
    x, se, rms = _lstsq(a, normal_force[rows])
    if x[0] <= 0:
        raise ValueError(f"{source}: the press reads {x[0]:.0f} N/m, the force falling as the "
                         f"tool goes deeper: {REVERSED}")
    margin = fits[1][0] / fits[0][0] if len(fits) > 1 else float("inf")
    return float(x[0]), float(se[0]), int(delay), float(rms), float(margin)
