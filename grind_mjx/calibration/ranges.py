"""cell.json from a fit: its point estimates, and the `env` block of CellConfig fields that
centres training on the cell and randomises around it (`train.py --config cell.json`)."""

from __future__ import annotations

from typing import Dict

import numpy as np

from grind_mjx.calibration.fit import Fitted

STIFFNESS_SPREAD = 1.25
"""Training draws the stiffness from [k / 1.25, k x 1.25]: a pass's and a part's own
variation, well beyond the fit's error (about 1 %)."""
SIGMAS = 3.0
"""The other ranges reach this many standard errors past the estimate."""


def env_block(fitted: Fitted) -> Dict:
    """CellConfig fields from the fit: the nominal stiffness and its range, the delay, the
    noise, ranges that hold the bias and drift found, and the tool estimate's error as the
    fit's own (the deploy loop compensates with the fitted tool)."""
    v, u = fitted.values, fitted.uncertainty
    k = float(v["stiffness_n_per_m"])
    bias = np.abs(v["sensor_bias_n"][:3]).max() + SIGMAS * max(u["sensor_bias_n"][:3])
    drift = v["sensor_drift_n_per_s"] + SIGMAS * u["sensor_drift_n_per_s"]
    mass = SIGMAS * u["tool_mass_kg"]
    return {"stiffness_nominal_n_per_m": round(k, 1),
            "stiffness_range_n_per_m": [round(k / STIFFNESS_SPREAD, 1),
                                        round(k * STIFFNESS_SPREAD, 1)],
            "sensor_delay_range_steps": [int(v["sensor_delay_steps"])] * 2,
            "sensor_noise_std_n": round(float(v["sensor_noise_std_n"]), 4),
            "sensor_bias_range_n": round(float(bias), 4),
            "sensor_drift_range_n_per_s": round(float(drift), 5),
            "tool_mass_error_range_kg": [round(-float(mass), 5), round(float(mass), 5)],
            "tool_com_error_m": round(float(SIGMAS * np.linalg.norm(u["tool_com_m"])), 5)}


def cell_document(fitted: Fitted, source: str) -> Dict:
    """cell.json's content: "fitted" (the point estimates), "uncertainty" (their standard
    errors), "residual", "env" (`env_block`) and "source" (the recording)."""
    def plain(value):
        if isinstance(value, (list, tuple, np.ndarray)):
            return [plain(x) for x in value]
        return value if isinstance(value, (str, int)) else float(value)

    return {"source": source,
            "fitted": {k: plain(x) for k, x in fitted.values.items()},
            "uncertainty": {k: plain(x) for k, x in fitted.uncertainty.items()},
            "residual": {k: float(x) for k, x in fitted.residual.items()},
            "env": env_block(fitted)}
