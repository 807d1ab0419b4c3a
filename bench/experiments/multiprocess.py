"""Several processes, one run, checked on one machine: 2 processes x 1 CPU device (gloo).

The suite's two-process tests (tests/test_multiprocess.py, tests/test_distributed.py)
keep checking the same: same networks, one writer, a clean exit.
"""

import common
from page import read, table, each

ABOUT = common.About("Several processes, one run", "two processes x one CPU device train one run "
                     "(gloo): same networks, same result, clean exit",
                     removed_after="39221c457c6d43add692ea99b3af3872eac834bb")


def render(results: list) -> list:
    return each(results, lambda r: table(
        ["check", "passed"], [[k.replace("_", " "), "yes" if v else "NO"]
                              for k, v in read(r, "result.json")["checks"].items()]))
