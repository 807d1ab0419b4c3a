"""Several passes: a raster over each part, the depth grid carried from pass to pass.

Runs `evaluate.py --no-mjx --episodes 1 --passes N` and keeps its raster.json and pictures.
"""

import glob
import os
import shutil
import sys
import tempfile
from typing import List

import common  # bench/common.py
from page import each, n3, read, table

ABOUT = common.About("Several passes", "a raster of passes per part in the twin, the depth grid "
                     "carried from pass to pass",
                     command="python bench/raster.py --policy runs/default/policy.npz", minutes=3)


def main(argv=None) -> int:
    parser = common.parser(__doc__, "raster")
    parser.add_argument("--policy", required=True, help="a policy.npz")
    parser.add_argument("--passes", type=int, default=5)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        wall_s = common.run_timed(["python", "evaluate.py", "--policy", args.policy, "--out", tmp,
                                   "--no-mjx", "--episodes", "1", "--passes", str(args.passes)])
        os.makedirs(args.out, exist_ok=True)
        for path in glob.glob(os.path.join(tmp, "raster*")):
            shutil.copy(path, args.out)
    common.save(args.out, {"command_wall_s": wall_s,
                                                        "policy": args.policy})
    return 0


def render(results: List[dict]) -> List[str]:
    def one(r):
        data = read(r, "raster.json")
        rows = [[wp, c, f"{m['passes']}", f"{m['stepover_mm']:.2f}", f"{m['depth_mean_um']:.2f}",
                 f"{m['expected_depth_um']:.2f}", n3(m["depth_cv"]), f"{m['max_over_mean']:.2f}",
                 f"{m['min_over_mean']:.2f}"] for wp, row in data.items() for c, m in row.items()]
        return table(["part", "controller", "passes", "stepover mm", "mean depth um",
                      "expected um", "CV", "max / mean", "min / mean"], rows)

    return ["A raster of passes, the depth grid carried from pass to pass "
            "([removal.md](removal.md#several-passes)):", ""] + each(results, one)


if __name__ == "__main__":
    sys.exit(main())
