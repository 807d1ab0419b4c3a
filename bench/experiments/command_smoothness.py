"""How smooth each controller's press is, in the twin: the change of dz between control periods.

evaluate.py reports the same figure per controller: `mean_abs_ddz_um`.
"""

import os
from typing import Dict

import common
from page import read, n3, thousands, table, each, FAMILY

ABOUT = common.About("Smoothness of the press", "the change of dz between control periods per "
                     "controller, in the twin",
                     removed_after="39221c457c6d43add692ea99b3af3872eac834bb")


def _controller_name(row: dict) -> str:
    """A row's controller; a policy is named by its run directory."""
    name = row["controller"]
    return os.path.basename(os.path.dirname(name)) if name.endswith(".npz") else name


def render(results: list) -> list:
    def one(r):
        rows = read(r, "result.json")["rows"]
        names = list(dict.fromkeys(_controller_name(row) for row in rows))
        cells: Dict[tuple, Dict[str, str]] = {}
        for row in rows:
            key = (FAMILY.get(row["workpiece"], row["workpiece"]), row["stiffness_n_per_m"])
            cells.setdefault(key, {})[_controller_name(row)] = (
                f"{n3(row['mean_abs_err_n'])} N, {row['mean_abs_ddz_um']:.1f} um")
        return table(["part, N/m", *names],
                     [[f"{part}, {thousands(k)}"] + [c.get(n, "-") for n in names]
                      for (part, k), c in cells.items()])

    return ["The force error (N) and how much the press changes between control periods "
            "(mean \\|dz_t - dz_(t-1)\\| after settling, um), per controller:", ""] + each(
                results, one)
