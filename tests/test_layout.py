"""The package's layers hold: the numpy-only modules never import JAX, each folder imports only
the folders below it, no two modules import each other in a cycle, and no module is too long
to read in one sitting."""

import ast
import os
import subprocess
import sys

import pytest

from conftest import ROOT

PACKAGE = os.path.join(ROOT, "grind_mjx")
LAYERS = {
    "task": {"task"},
    "control": {"task", "control"},
    "twin": {"task", "control", "twin"},
}
"""Folder -> the folders of grind_mjx its modules may import (the numpy-only layers)."""
NUMPY_ONLY_MODULES = ("grind_mjx.policy_io", "grind_mjx.cli", "grind_mjx.api",
                      "grind_mjx.runtime", "grind_mjx.training.run_config",
                      "grind_mjx.training.presets", "grind_mjx.training.launch")
"""Modules outside the numpy-only folders that must import without JAX too."""
JAX_MODULES = ("grind_mjx.evaluation.mjx_child",)
"""The one module of evaluation/ that runs JAX (in its own process)."""
MAX_LINES = 400
JAX_PACKAGES = ("jax", "jaxlib", "flax", "brax", "optax", "orbax")


def module_names():
    """Every module of the package, dotted, from the files on disk."""
    names = []
    for folder, _, files in os.walk(PACKAGE):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), ROOT)[:-3].replace(os.sep, ".")
                names.append(rel[:-len(".__init__")] if rel.endswith(".__init__") else rel)
    return sorted(names)


def path_of(name):
    path = os.path.join(ROOT, *name.split("."))
    return os.path.join(path, "__init__.py") if os.path.isdir(path) else path + ".py"


def imports_of(name, modules):
    """The grind_mjx modules `name` imports anywhere in its file (a lazy import in a function
    counts: it is a dependency all the same), and every top-level package it imports."""
    tree = ast.parse(open(path_of(name)).read())
    package = name if path_of(name).endswith("__init__.py") else name.rpartition(".")[0]
    found, external = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]
                                + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                       for a in node.names]
        else:
            continue
        for t in targets:
            if t.split(".")[0] == "grind_mjx":
                while t not in modules:
                    t = t.rpartition(".")[0]
                if t != name:
                    found.add(t)
            else:
                external.add(t.split(".")[0])
    return found, external


@pytest.fixture(scope="module")
def graph():
    modules = set(module_names())
    return {m: imports_of(m, modules) for m in modules}


def folder(name):
    parts = name.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and os.path.isdir(
        os.path.join(PACKAGE, parts[1]))) else None


def test_every_folder_imports_only_the_layers_below_it(graph):
    bad = []
    for name, (internal, _) in graph.items():
        allowed = LAYERS.get(folder(name))
        if allowed is None:
            continue
        for target in internal:
            if target != "grind_mjx" and folder(target) not in allowed:
                bad.append(f"{name} imports {target}")
    assert not bad, bad


def test_the_numpy_only_layers_never_import_jax_anywhere(graph):
    bad = [f"{name} imports {pkg}" for name, (_, external) in graph.items()
           if folder(name) in LAYERS for pkg in external if pkg in JAX_PACKAGES]
    assert not bad, bad


def test_no_module_imports_another_in_a_cycle(graph):
    # package __init__ -> its own children is how a package gathers its names, not a cycle
    edges = {m: {t for t in internal if not t.startswith(m + ".")}
             for m, (internal, _) in graph.items()}
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = "open"
        for target in sorted(edges.get(node, ())):
            if state.get(target) == "open":
                cycles.append(stack[stack.index(target):] + [target])
            elif target not in state:
                visit(target, stack + [target])
        state[node] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


def test_every_folder_says_what_lives_there_and_no_module_is_over_400_lines():
    for name in module_names():
        with open(path_of(name)) as f:
            lines = f.read().splitlines()
        assert len(lines) <= MAX_LINES, (name, len(lines))
        if path_of(name).endswith("__init__.py") and name != "grind_mjx":
            assert lines and lines[0].startswith('"""'), name


def test_numpy_only_modules_import_in_a_fresh_interpreter_without_jax():
    names = [m for m in module_names() if folder(m) in (*LAYERS, "evaluation")
             and m not in JAX_MODULES] + list(NUMPY_ONLY_MODULES)
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {JAX_PACKAGES!r})\n"
            "assert not bad, bad\n"
            "print('ok', len(sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": ROOT}, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("ok"), out.stdout + out.stderr
