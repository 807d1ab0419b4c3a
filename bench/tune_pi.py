"""Grid-search the PI baseline's gains at the nominal stiffness (the twin, numpy only).

    python bench/tune_pi.py
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from grind_mjx.baselines import tune_pi  # noqa: E402

if __name__ == "__main__":
    result = tune_pi()
    for (kp, ki), err in sorted(result["table"].items()):
        print(f"kp {kp:4.2f}  ki {ki:4.2f}  mean|F-Ft| {err:7.3f} N")
    print(f"best: {result['best']}  ({result['best_mean_abs_err_n']:.3f} N)")
