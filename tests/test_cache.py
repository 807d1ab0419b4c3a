"""The persistent compilation cache: on by default in a per-user, per-CPU directory; "off"
turns it off. (That a second run loads every program from it, quietly, is checked by
test_training.test_same_seed_gives_identical_parameters.)"""

import os

from grind_mjx import runtime


def test_default_directory_is_per_user_and_per_cpu(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = runtime.default_cache_dir()
    assert os.path.dirname(path) == str(tmp_path / "grind_mjx" / "jax")
    assert path == runtime.default_cache_dir()  # the same CPU, the same key


def test_off_turns_it_off(monkeypatch):
    monkeypatch.setenv(runtime.CACHE_ENV, "off")
    assert runtime.enable_compilation_cache() is None
    monkeypatch.setenv(runtime.CACHE_ENV, "somewhere")
    runtime.disable_compilation_cache()
    assert os.environ[runtime.CACHE_ENV] == "off"
