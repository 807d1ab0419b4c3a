"""The benchmarks' runner.

    python -m bench list              # every benchmark: its description, command and time
    python -m bench run NAME [ARGS]   # one benchmark, as `python bench/NAME.py ARGS` runs it

The times are rough: the last measurement on 2 CPU cores, or an estimate. A concluded study's
script is gone; its data and conclusion are in bench/results/ and docs/experiments.md.
"""

import os
import runpy
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import report


def listing() -> str:
    rows = []
    for module in sorted(report.modules().values(), key=lambda m: m.PATH):
        about = module.ABOUT
        rows.append(f"{module.PATH[len('bench/'):-3]:<20} ~{about.minutes:>3g} min  "
                    f"{about.description}\n{'':<20} {about.command}")
    return "\n".join(rows)


def path_of(name: str) -> str:
    """The module file of a benchmark name; SystemExit naming the known ones if none."""
    known = {m.PATH[len("bench/"):-3]: m.PATH for m in report.modules().values()}
    if name in known:
        return os.path.join(report.common.ROOT, known[name])
    if os.path.isdir(os.path.join(report.common.RESULTS, name)):
        raise SystemExit(f"python -m bench run: {name} is a concluded study, its script "
                         f"removed: its data are in bench/results/{name}/ and its conclusion "
                         "in docs/experiments.md")
    raise SystemExit(f"python -m bench run: no benchmark {name!r}; known: "
                     f"{', '.join(sorted(known))}")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["list"]:
        print(listing())
        return 0
    if argv[:1] == ["run"] and len(argv) >= 2:
        path = path_of(argv[1])
        sys.argv = [path, *argv[2:]]  # the module records its command from sys.argv
        return runpy.run_path(path, run_name="bench_run")["main"](argv[2:])
    asked = argv[:1] in (["-h"], ["--help"])
    print(__doc__.split("\n\n")[1], file=sys.stdout if asked else sys.stderr)
    return 0 if asked else 2


if __name__ == "__main__":
    sys.exit(main())
