"""How a benchmark writes its section of docs/results.md: its data files, the numbers' formats,
tables, and where each result came from."""

import csv
import json
import re
from typing import Callable, List

FAMILY = {"planar": "planar", "curved": "curved", "procedural": "random parts",
          "heightmap": "height map"}


def read(result: dict, name: str):
    """A data file of a result: JSON as Python values, CSV as a list of row dicts."""
    path = result["files"][name]
    with open(path, newline="") as f:
        return list(csv.DictReader(f)) if name.endswith(".csv") else json.load(f)


def n3(x) -> str:
    return f"{x:.3f}"


def duration(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s} s" if m else f"{s} s"


def thousands(x: float) -> str:
    return f"{x:,.0f}"


def table(header: List[str], rows: List[List[str]]) -> List[str]:
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(r) + " |" for r in rows])


def shown_command(meta: dict) -> str:
    """A result's command as the pages show it. One whose code is not in this tree shows its
    command without "python", so no one takes it for one to run (the docs' tests run every
    one): `"code_in_repository": false` (never committed) or `"code_removed_after": COMMIT`
    (a concluded study's script, removed after that commit)."""
    as_run = re.sub(r"(^|; )python ", r"\1", meta["command"])
    if meta.get("code_removed_after"):
        return f"run on code removed after commit `{meta['code_removed_after'][:12]}`: `{as_run}`"
    if not meta.get("code_in_repository", True):
        return f"run on code not in the repository: `{as_run}`"
    return f"`{meta['command']}`"


def provenance(result: dict) -> List[str]:
    """Where a result came from: its command, date, commit, machine and folder."""
    m = result["meta"]
    machine_ = m["machine"]
    gpu = ", ".join(machine_["gpu"]) if machine_.get("gpu") else "no GPU"
    alone = {True: "alone", False: "beside other jobs", None: "load not recorded"}[m["alone"]]
    note = f" ({m['note']})" if m.get("note") else ""
    return [f"{shown_command(m)}{note}", "",
            f"{m['date']}, commit `{(m['commit'] or '?')[:12]}`, {machine_['cpu']}, "
            f"{machine_['cores']} cores, {gpu}, {alone}. Data: `{result['dir']}/`."]


def each_result(results: List[dict], render: Callable[[dict, dict], List[str]],
                name: str = "result.json") -> List[str]:
    """`each` with `render(result, data)`, data the result's file `name`."""
    return each(results, lambda r: render(r, read(r, name)))


def each(results: List[dict], render: Callable[[dict], List[str]] = lambda r: []) -> List[str]:
    """`render(result)` of every result, each followed by where it came from."""
    lines = []
    for r in results:
        body = render(r)
        lines += (body + [""] if body else []) + provenance(r) + [""]
    return lines
