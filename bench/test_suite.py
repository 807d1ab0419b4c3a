"""The test suite's own time: the full suite and the fast tier, as the README gives them.

Runs pytest as the README does and records what passed, what was left out and the wall-clock
time. For CI's figure, run it in a fresh clone after `bash .ci/run` has made the environment.
"""

import re
import subprocess
import sys
import time
from typing import List

import common  # bench/common.py
from page import duration, each, read, table

ABOUT = common.About("The test suite", "the full suite's and the fast tier's wall-clock time on "
                     "this machine", command="python bench/test_suite.py --tier fast", minutes=2)
TIERS = {"full": [], "fast": ["-m", "not slow"]}


def counts(output: str) -> dict:
    """pytest's last line ("851 passed, 3 deselected in 790.1s") as numbers."""
    last = output.strip().splitlines()[-1]
    return {k: int(n) for n, k in re.findall(r"(\d+) (passed|failed|deselected|skipped)", last)}


def main(argv=None) -> int:
    parser = common.parser(__doc__, "test_suite")
    parser.add_argument("--tier", choices=sorted(TIERS), default="full")
    args = parser.parse_args(argv)
    t0 = time.time()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "2", *TIERS[args.tier]],
                          cwd=common.ROOT, capture_output=True, text=True)
    wall_s = time.time() - t0
    print(done.stdout[-2000:])
    found = counts(done.stdout)
    common.save(args.out, {"passed": found.get("passed", 0), "failed": found.get("failed", 0),
                           "deselected": found.get("deselected", 0), "wall_s": round(wall_s, 2)})
    return done.returncode


def render(results: List[dict]) -> List[str]:
    rows = []
    for r in results:
        data = read(r, "result.json")
        rows.append([r["meta"]["variant"], f"`{r['meta']['command']}`", str(data["passed"]),
                     str(data.get("deselected", 0)), duration(data["wall_s"])])
    return (["The suite's own time, on a fresh clone (`bash .ci/run` installs into a new "
             "virtual environment first) and the fast tier:", ""]
            + table(["tier", "command", "passed", "left out", "wall"], rows) + [""]
            + each(results, lambda r: []))


if __name__ == "__main__":
    sys.exit(main())
