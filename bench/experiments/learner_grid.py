"""The learner's shape for a CPU: `python train.py` to the quality bar for a grid of PPO
settings (batch shapes, step-size schedules, critic sizes, the observation's history).

Concluded: its conclusion is in docs/experiments.md and its rows in
bench/results/learner_grid/; the grid's script, bench/learner_grid.py, was removed after commit
17f99a3af76a. A point is rerun by hand as `python bench/quality_bar.py -- FLAGS`.
"""

import common
from page import read

ABOUT = common.About("learner_grid", "the learner's shape for a CPU: PPO settings to the quality "
                     "bar", removed_after="17f99a3af76a81cd294e1e3599f0af4783dfa2a6")


def experiment_lines(result: dict) -> list:
    """One line per grid point under the variant's line on the experiments page."""
    return [f"  - `{' '.join(row['flags'])}`: summary "
            f"{row['summary_ppo_mean_abs_err_n']['planar']:.3f} / "
            f"{row['summary_ppo_mean_abs_err_n']['curved']:.3f} N, "
            f"{'met' if row['met'] else 'missed'}"
            for row in read(result, "result.json")["rows"]]
