"""The benchmarks as a suite: `python -m bench list` names every module, each module owns its
section of the results page and a command that parses, and the runner refuses an unknown
name. (The pages themselves are checked in test_docs.py.)"""

import glob
import os
import shlex

import pytest

from conftest import ROOT
from test_docs import _check, _load

HELPERS = {"__init__", "__main__", "common", "page", "report"}


@pytest.fixture(scope="module")
def runner():
    return _load(os.path.join(ROOT, "bench", "__main__.py"), "bench_runner")


def bench_files():
    return sorted(p for p in glob.glob(os.path.join(ROOT, "bench", "*.py"))
                  + glob.glob(os.path.join(ROOT, "bench", "experiments", "*.py"))
                  if os.path.basename(p)[:-3] not in HELPERS)


def test_the_list_names_every_benchmark_with_what_it_does(runner):
    listing = runner.listing()
    for path in bench_files():
        name = os.path.relpath(path, os.path.join(ROOT, "bench"))[:-3]
        line = next((ln for ln in listing.splitlines() if ln.startswith(name + " ")), None)
        assert line and len(line.split()) > 4, f"{name} is not listed with a description"
    assert "python bench/tool_follow.py" in listing and "experiments/step_levers" in listing


def test_every_benchmark_owns_its_section_and_its_results_folder(runner):
    modules = runner.report.modules()
    assert len(modules) == len(bench_files())  # one results folder per module
    for folder, module in modules.items():
        assert module.ABOUT.title and module.ABOUT.description, module.PATH
        if os.path.isdir(os.path.join(ROOT, "bench", "results", folder)):
            assert callable(getattr(module, "render", None)) or hasattr(
                module, "experiment_lines"), module.PATH
        # a benchmark runs (main) unless it is a concluded study, kept as its data
        assert hasattr(module, "main") != bool(module.ABOUT.removed_after), module.PATH


@pytest.mark.parametrize("path", bench_files(), ids=lambda p: os.path.relpath(p, ROOT))
def test_every_benchmarks_own_command_parses(path, runner, monkeypatch, capsys):
    module = _load(path, "bench_about_" + os.path.basename(path)[:-3])
    if module.ABOUT.command is None:
        return
    tokens = shlex.split(module.ABOUT.command)
    assert tokens[:2] == ["python", os.path.relpath(path, ROOT)], module.ABOUT.command
    _check(tokens[1], tokens[2:], monkeypatch, capsys)


def test_the_runner_refuses_an_unknown_benchmark_naming_the_known_ones(runner):
    with pytest.raises(SystemExit, match="no benchmark 'nope'; known: .*tool_follow"):
        runner.main(["run", "nope"])
    with pytest.raises(SystemExit, match="has its data, not a measurement"):
        runner.main(["run", "step_levers"])


def test_the_report_and_each_module_stay_small():
    for path in bench_files() + [os.path.join(ROOT, "bench", n + ".py") for n in HELPERS]:
        with open(path) as f:
            lines = sum(1 for _ in f)
        limit = 150 if path.endswith("report.py") else 250
        assert lines <= limit, f"{os.path.relpath(path, ROOT)}: {lines} lines (at most {limit})"
