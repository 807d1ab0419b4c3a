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
                  if os.path.basename(p)[:-3] not in HELPERS)


def test_the_list_names_every_benchmark_with_what_it_does(runner):
    listing = runner.listing()
    for path in bench_files():
        name = os.path.relpath(path, os.path.join(ROOT, "bench"))[:-3]
        line = next((ln for ln in listing.splitlines() if ln.startswith(name + " ")), None)
        assert line and len(line.split()) > 4, f"{name} is not listed with a description"
    assert "python bench/tool_follow.py" in listing and "step_levers" not in listing


def test_every_benchmark_owns_its_section_and_its_results_folder(runner):
    modules = runner.report.modules()
    assert len(modules) == len(bench_files())  # one results folder per module
    for folder, module in modules.items():
        assert module.ABOUT.title and module.ABOUT.description, module.PATH
        assert callable(module.main), module.PATH
        if os.path.isdir(os.path.join(ROOT, "bench", "results", folder)):
            assert callable(getattr(module, "render", None)), module.PATH


def test_a_results_folder_without_a_module_is_a_concluded_study():
    """A study whose script was removed keeps its data, each variant with a conclusion, its
    title and the commit its script was last in (the pages show its command as run there)."""
    from test_docs import _load as load

    report = load(os.path.join(ROOT, "bench", "report.py"), "bench_report_for_studies")
    modules = report.modules()
    studies = {r["meta"]["benchmark"]: r for r in report.load_results()
               if r["meta"]["benchmark"] not in modules}
    assert {"step_levers", "depth_profile", "removal"} <= set(studies)
    for r in (r for r in report.load_results() if r["meta"]["benchmark"] in studies):
        assert r["meta"]["status"] != "current", r["dir"]
        assert r["meta"]["conclusion"] and r["meta"]["title"], r["dir"]
        assert len(r["meta"]["code_removed_after"]) == 40, r["dir"]


@pytest.mark.parametrize("path", bench_files(), ids=lambda p: os.path.relpath(p, ROOT))
def test_every_benchmarks_own_command_parses(path, runner, monkeypatch, capsys):
    module = _load(path, "bench_about_" + os.path.basename(path)[:-3])
    tokens = shlex.split(module.ABOUT.command)
    assert tokens[:2] == ["python", os.path.relpath(path, ROOT)], module.ABOUT.command
    _check(tokens[1], tokens[2:], monkeypatch, capsys)


def test_the_runner_refuses_an_unknown_benchmark_naming_the_known_ones(runner):
    with pytest.raises(SystemExit, match="no benchmark 'nope'; known: .*tool_follow"):
        runner.main(["run", "nope"])
    with pytest.raises(SystemExit, match="step_levers is a concluded study.*bench/results/step"):
        runner.main(["run", "step_levers"])


def test_the_report_and_each_module_stay_small():
    total = 0
    for path in bench_files() + [os.path.join(ROOT, "bench", n + ".py") for n in HELPERS]:
        with open(path) as f:
            lines = sum(1 for _ in f)
        limit = 150 if path.endswith("report.py") else 250
        assert lines <= limit, f"{os.path.relpath(path, ROOT)}: {lines} lines (at most {limit})"
        total += lines
    assert total <= 2200, f"bench/ holds {total} lines of Python (at most 2,200)"


def test_the_time_split_of_a_run_is_read_from_its_progress(tmp_path, monkeypatch):
    """quality_bar.time_split on a run whose epochs take 40 s after a first one of 55 s (15 s
    compiling), started 12.5 s after the command: the figures worked out by hand."""
    import csv

    from test_docs import _load as load

    monkeypatch.syspath_prepend(os.path.join(ROOT, "bench"))  # its `import common`
    quality_bar = load(os.path.join(ROOT, "bench", "quality_bar.py"), "bench_quality_bar")
    reached = [60.0] + [115.0 + 40.0 * i for i in range(5)]
    with open(tmp_path / "progress.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["step", "reached_s", "elapsed_s", "eval_planar_mean_abs_force_error_n",
                         "eval_curved_mean_abs_force_error_n", "eval_mean_abs_force_error_n"])
        for i, t in enumerate(reached):
            writer.writerow([286720 * (i + 1), t, t + 3.0, 0.5 - 0.08 * i, 0.6 - 0.09 * i, 0.5])
    (tmp_path / "config.json").write_text("{}")
    start = os.path.getmtime(tmp_path / "config.json") - 12.5
    split = quality_bar.time_split(str(tmp_path), start, 420.0)
    # both parts within 0.3 N first at the fifth row (curved 0.24), within 0.2 N at the sixth
    assert split["bands_n"]["0.3"] == {"steps": 5 * 286720, "seconds": 115 + 120 + 3 + 12.5}
    assert split["bands_n"]["0.2"] == {"steps": 6 * 286720, "seconds": 115 + 160 + 3 + 12.5}
    assert split["before_training_s"] == 72.5 and split["compile_training_s"] == 15.0
    assert split["steady_training_steps_per_s"] == round(286720 / 40, 1)
    assert split["after_training_s"] == 420.0 - (275.0 + 3 + 12.5)
    assert quality_bar.time_split(str(tmp_path))["before_training_s"] == 60.0  # from config.json
