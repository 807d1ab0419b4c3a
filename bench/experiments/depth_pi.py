"""The PI given the force for the depth: does a classical controller that tracks F* grind to
depth? On the removal preset's cell and evaluate.py's sweep episodes (the same episodes and
sensor noise as `evaluate.py --sweep-stiffness`, seed 0), in the twin.

The controllers: "pi", the tuned PI at the constant target; "scheduled_pi", the
stiffness-scheduled PI at the constant target; "depth_pi_x<s>", the stiffness-scheduled PI
tracking F* of the coming period, as the removal policy observes it, both gains times s.
"""

import common
from page import n3, table, each_result

ABOUT = common.About("A PI given the force for the depth", "the scheduled PI tracking the force "
                     "for the depth, on the removal preset's cell",
                     removed_after="39221c457c6d43add692ea99b3af3872eac834bb")


def render(results: list) -> list:
    def one(r, data):
        controllers = list(next(iter(next(iter(data["parts"].values())).values())))
        rows = [[wp, stiffness] + [f"{n3(by[c]['depth_cv'])} ({by[c]['peak_ratio']:.2f})"
                                   for c in controllers]
                for wp, by_k in data["parts"].items() for stiffness, by in by_k.items()]
        return ([f"{data['episodes_per_point']} sweep episodes per part and stiffness; the "
                 "centre-line depth's CV, and in brackets the deepest point over h*:", ""]
                + table(["part", "N/m"] + controllers, rows))

    return ["Classical controllers on the removal preset's cell and evaluate.py's sweep "
            "episodes: the PIs at the constant target, and the scheduled PI tracking the force "
            "for the depth F* that the removal policy observes, its gains times 0.5-4 "
            "(depth_pi_x<scale>, `bench/experiments/depth_pi.py`'s docstring). The removal policy's rows "
            "on the same episodes are in [Grinding to depth](#grinding-to-depth):", ""] + each_result(results, one)
