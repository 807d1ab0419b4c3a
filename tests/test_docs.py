"""The manual holds: every command it shows parses, every figure it claims from a results file
matches that file, the generated pages (results, experiments, configuration) are current, and
the project speaks of the software only."""

import argparse
import dataclasses
import glob
import importlib.util
import os
import re
import shlex
import subprocess

import pytest

from conftest import ROOT

MANUAL = sorted([os.path.join(ROOT, "README.md"), *glob.glob(os.path.join(ROOT, "docs", "*.md"))])
COMMAND = re.compile(r"python (train\.py|evaluate\.py|deploy\.py|calibrate\.py|bench/[\w/]+\.py"
                     r"|-m (?:grind_mjx[\w.]*|bench))((?: +[^`\n;|&#)]*)?)")
CLAIM = re.compile(r"\[([^\]]+)\]\(((?:\.\./)?bench/results/[^)#\s]+)#([^)\s]+)\)")


def manual_commands():
    """(file, command line) for every command the manual shows, continuation lines joined."""
    out = []
    for path in MANUAL:
        text = open(path).read().replace("\\\n", " ")
        for m in COMMAND.finditer(text):
            out.append((os.path.relpath(path, ROOT), f"python {m.group(1)}{m.group(2)}".strip()))
    return out


class _Parsed(Exception):
    """Raised by the patched argparse once a script's arguments have parsed."""


def _parse_only(monkeypatch):
    """argparse parses, then stops the script before it does anything."""
    real_parse_known = argparse.ArgumentParser.parse_known_args

    def parse_known_args(self, args=None, namespace=None):
        self.allow_abbrev = False  # a renamed flag must fail, not match the start of another
        result = real_parse_known(self, args, namespace)
        raise _Parsed(result)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", parse_known_args)


def _load(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _check_train_args(argv, monkeypatch=None):
    from grind_mjx import cli

    if monkeypatch:  # a --config file the manual names is the user's, not the repository's
        monkeypatch.setattr(cli, "with_config_file", lambda path, env, ppo: (env, ppo))
    try:
        cli.parse_train_args(argv, description="")
    except SystemExit as exc:
        assert exc.code == 0, f"train.py {shlex.join(argv)}: exit {exc.code}"


def _check(script, argv, monkeypatch, capsys):
    if script == "train.py":
        _check_train_args(argv, monkeypatch)
        return
    if script in ("evaluate.py", "deploy.py", "calibrate.py"):
        from grind_mjx import cli

        module = _load(os.path.join(ROOT, script), script[:-3] + "_under_test")
        try:
            _, env_flags = module.parse(argv)
        except SystemExit as exc:
            assert exc.code == 0, f"{script} {shlex.join(argv)}: exit {exc.code}"
            return
        cli.parse(cli.EnvArgs, env_flags, description="", default=cli.EnvArgs())
        return
    monkeypatch.syspath_prepend(os.path.join(ROOT, "bench"))
    if script == "-m bench":
        module = _load(os.path.join(ROOT, "bench", "__main__.py"), "bench_runner")
    elif script.startswith("-m "):
        module = importlib.import_module(script[3:])
    else:
        module = _load(os.path.join(ROOT, script), "bench_" + os.path.basename(script)[:-3])
    _parse_only(monkeypatch)
    with pytest.raises((_Parsed, SystemExit)) as caught:
        module.main(argv)
    if caught.type is SystemExit:
        assert caught.value.code == 0, f"{script} {shlex.join(argv)}: exit {caught.value.code}"
        return
    parsed, extra = caught.value.args[0]
    assert not extra, f"{script}: unknown arguments {extra}"
    if getattr(parsed, "train_args", None):  # bench scripts that pass flags on to train.py
        _check_train_args(parsed.train_args)


def test_the_manual_shows_commands():
    scripts = {cmd.split()[1] for _, cmd in manual_commands()}
    assert {"train.py", "evaluate.py"} <= scripts, scripts
    assert any(s.startswith("bench/") for s in scripts), scripts


@pytest.mark.parametrize("where, command", manual_commands())
def test_every_command_the_manual_shows_parses(where, command, monkeypatch, capsys):
    tokens = [t for t in shlex.split(command) if t != "..."]
    script, argv = tokens[1], tokens[2:]
    if script == "-m":
        script, argv = f"-m {tokens[2]}", tokens[3:]
    _check(script, argv, monkeypatch, capsys)


def _value(data, key):
    for part in key.split("."):
        data = data[int(part)] if isinstance(data, list) else data[part]
    return data


def _matches(text, value):
    """Whether a figure as written ("0.153 N", "2 min 57 s", "11,490") is `value` at the
    precision written."""
    m = re.fullmatch(r"(?:(\d+) min )?(\d+) s", text.strip())
    if m:
        return int(m.group(1) or 0) * 60 + int(m.group(2)) == int(round(value))
    m = re.match(r"-?[\d,]*\.?\d+", text.strip())
    assert m, f"no number in {text!r}"
    written = m.group(0).replace(",", "")
    decimals = len(written.split(".")[1]) if "." in written else 0
    return round(float(value), decimals) == float(written)


def manual_claims():
    out = []
    for path in MANUAL:
        for m in CLAIM.finditer(open(path).read()):
            out.append((os.path.relpath(path, ROOT), m.group(1), m.group(2), m.group(3)))
    return out


def test_the_readme_claims_its_headline_figures_from_results_files():
    assert sum(where == "README.md" for where, *_ in manual_claims()) >= 6


@pytest.mark.parametrize("where, text, target, key", manual_claims())
def test_every_claimed_figure_matches_its_results_file(where, text, target, key):
    import json

    path = os.path.normpath(os.path.join(ROOT, os.path.dirname(where), target))
    assert os.path.isfile(path), f"{where}: {target} does not exist"
    with open(path) as f:
        value = _value(json.load(f), key)
    assert _matches(text, value), f"{where}: {text!r} but {target}#{key} is {value!r}"


def test_results_and_experiments_pages_are_generated_from_the_data():
    report = _load(os.path.join(ROOT, "bench", "report.py"), "bench_report")
    results = report.load_results()  # raises on a folder without complete metadata
    assert len(results) >= 10
    for r in results:
        machine = r["meta"]["machine"]
        assert {"cpu", "cores", "gpu"} <= set(machine), r["dir"]
        assert r["meta"]["status"] in ("current", "superseded", "dropped", "concluded"), r["dir"]
        assert r["meta"]["status"] == "current" or r["meta"].get("conclusion"), r["dir"]
    assert report.main(["--check"]) == 0, "run python bench/report.py"


def test_configuration_page_is_generated_from_the_field_docstrings():
    from grind_mjx import config_docs
    from grind_mjx.task.config import CellConfig

    assert config_docs.main(["--check"]) == 0, "run python -m grind_mjx.config_docs"
    docs = config_docs.field_docs(CellConfig)
    assert "N/m" in docs["stiffness_nominal_n_per_m"]
    leaves = [n for n in docs if not dataclasses.is_dataclass(getattr(CellConfig(), n))]
    assert leaves and all(f"`--env.{name}` |" in config_docs.page() for name in leaves)


WORD = "sess" + "ion"  # spelled apart, so that this file does not match itself
FORBIDDEN = [
    (re.compile(rf"\b{WORD}s?\b", re.I),
     re.compile(rf'scope="{WORD}"|Inference{WORD}|\b{WORD}\.(run|get_modelmeta)|'
                rf"\b{WORD} = ", re.I)),
    (re.compile(r"\b[Ii]ssues? \d+\b"), None),
    (re.compile(r"\b" + "shared" + "/"), None),
    (re.compile("this project" + "'s machine|lent to" + " this project", re.I), None),
]


def test_the_project_speaks_of_the_software_only():
    files = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT,
                           check=True).stdout.split()
    bad = []
    for name in files:
        if name.endswith((".png", ".npz", ".onnx", ".csv")):
            continue
        with open(os.path.join(ROOT, name), errors="replace") as f:
            for number, line in enumerate(f, 1):
                for pattern, allowed in FORBIDDEN:
                    hit = pattern.search(line)
                    if hit and not (allowed and allowed.search(line)):
                        bad.append(f"{name}:{number}: {line.strip()[:90]}")
    assert not bad, "\n".join(bad[:40])


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _anchors(path):
    """GitHub's anchors of a markdown file's headings."""
    report = _load(os.path.join(ROOT, "bench", "report.py"), "bench_report")
    with open(path) as f:
        return {report.anchor(line.lstrip("#").strip()) for line in f if line.startswith("#")}


def test_every_link_in_the_manual_resolves():
    broken = []
    for path in [*MANUAL, os.path.join(ROOT, "CHANGELOG.md")]:
        text = re.sub(r"`[^`\n]*`", "", open(path).read())  # code spans are not links
        for target in LINK.findall(text):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            file, _, anchor = target.partition("#")
            resolved = os.path.normpath(os.path.join(os.path.dirname(path), file)) if file else path
            if not os.path.exists(resolved):
                broken.append(f"{os.path.relpath(path, ROOT)}: {target} (no such file)")
            elif anchor and resolved.endswith(".md") and anchor not in _anchors(resolved):
                broken.append(f"{os.path.relpath(path, ROOT)}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


def readme_bullets():
    """The README's top-level bullets as a reader sees them: link targets dropped, continuation
    lines joined."""
    bullets, text = [], open(os.path.join(ROOT, "README.md")).read()
    for line in text.splitlines():
        if line.startswith("- "):
            bullets.append(line[2:])
        elif bullets and bullets[-1] and line.startswith("  ") and line.strip():
            bullets[-1] += " " + line.strip()
        else:
            bullets.append(None)
    return [re.sub(r"\]\([^)]*\)", "]", b) for b in bullets if b]


def test_the_readme_shows_the_result_in_short_bullets():
    readme = open(os.path.join(ROOT, "README.md")).read()
    for figure in ("docs/cell.png", "docs/normal_force.png", "docs/sweep.png"):
        assert f"]({figure})" in readme, figure
    long = [b[:60] for b in readme_bullets() if len(b.split()) > 60]
    assert readme_bullets() and not long, long


def test_the_changelog_keeps_a_changelog():
    """Keep a Changelog's form: a heading per release, its changes under Added, Changed,
    Deprecated, Removed, Fixed or Security, one line each; short enough to scan."""
    lines = open(os.path.join(ROOT, "CHANGELOG.md")).read().splitlines()
    assert len(lines) <= 150, len(lines)
    releases = [ln for ln in lines if ln.startswith("## ")]
    assert releases[0] == "## [Unreleased]"
    assert all(re.fullmatch(r"## \[\d+\.\d+\.\d+\] - \d{4}-\d{2}-\d{2}", r) for r in releases[1:])
    kinds = {ln[4:] for ln in lines if ln.startswith("### ")}
    assert kinds <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}, kinds
    body = lines[lines.index(releases[0]):]
    stray = [ln for ln in body if ln and not ln.startswith(("#", "- "))]
    assert not stray, stray[:3]  # a change is one line; no paragraphs
