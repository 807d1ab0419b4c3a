"""The benchmarks' runner.

    python -m bench list              # every benchmark: its description, command and time
    python -m bench run NAME [ARGS]   # one benchmark, as `python bench/NAME.py ARGS` runs it

NAME is a module of bench/ or bench/experiments/ (`tool_follow`, `experiments/step_levers`,
or just `step_levers`). The times are rough: the last measurement on 2 CPU cores, or an estimate; each module's docstring says
what its flags do.
"""

from __future__ import annotations

import os
import runpy
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import report


def listing() -> str:
    rows = []
    for module in sorted(report.modules().values(), key=lambda m: m.PATH):
        where = "experiment" if "experiments" in module.PATH else "benchmark"
        about = module.ABOUT
        command = about.command or ("data only: its script was removed after commit "
                                    f"{about.removed_after[:12]}")
        minutes = f"~{about.minutes:>3g} min" if about.minutes is not None else " " * 8
        rows.append(f"{module.PATH[len('bench/'):-3]:<34} {where:<10} {minutes}  "
                    f"{about.description}\n{'':<34} {command}")
    return "\n".join(rows)


def path_of(name: str) -> str:
    """The module file of a benchmark name; SystemExit naming the known ones if none."""
    known = {m.PATH[len("bench/"):-3]: m.PATH for m in report.modules().values()}
    known.update({os.path.basename(k): v for k, v in known.items()})
    if name not in known:
        raise SystemExit(f"python -m bench run: no benchmark {name!r}; known: "
                         f"{', '.join(sorted(k for k in known if '/' not in k))}")
    return os.path.join(os.path.dirname(HERE), known[name])


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["list"] and len(argv) == 1:
        print(listing())
        return 0
    if argv[:1] == ["run"] and len(argv) >= 2:
        path = path_of(argv[1])
        sys.argv = [path, *argv[2:]]  # the module records its command from sys.argv
        sys.path.insert(0, os.path.dirname(path))
        module = runpy.run_path(path, run_name="bench_run")
        if "main" not in module:  # a concluded study: its data and its section
            raise SystemExit(f"python -m bench run: {argv[1]} has its data, not a measurement")
        return module["main"](argv[2:])
    print(__doc__.split("\n\n")[1], file=sys.stdout if argv[:1] in (["-h"], ["--help"]) else sys.stderr)
    return 0 if argv[:1] in (["-h"], ["--help"]) else 2


if __name__ == "__main__":
    sys.exit(main())
