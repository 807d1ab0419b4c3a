"""Multi-process runs: the topology is checked before anything starts. (The 2-process training
run itself is tests/test_multiprocess.py.)"""

import pytest

from conftest import run_script
from grind_mjx.training.distributed import Topology


def test_no_topology_is_a_single_process_run(monkeypatch):
    for name in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"):
        monkeypatch.delenv(name, raising=False)
    assert Topology.resolve(None, None, None) is None


def test_flags_fall_back_on_the_standard_environment_variables(monkeypatch):
    monkeypatch.setenv("JAX_COORDINATOR_ADDRESS", "10.0.0.1:1234")
    monkeypatch.setenv("JAX_NUM_PROCESSES", "4")
    monkeypatch.setenv("JAX_PROCESS_ID", "3")
    assert Topology.resolve(None, None, None) == Topology("10.0.0.1:1234", 4, 3)
    assert Topology.resolve("host:99", None, 1) == Topology("host:99", 4, 1)  # flags win


@pytest.mark.parametrize("given, field", [
    (("localhost", 2, 0), "--coordinator"),
    (("localhost:0", 2, 0), "--coordinator"),
    (("localhost:123", 0, 0), "--num-processes"),
    (("localhost:123", 2, 2), "--process-id"),
    (("localhost:123", 2, -1), "--process-id"),
    (("localhost:123", None, 0), "--num-processes N"),
])
def test_bad_topology_names_the_flag(monkeypatch, given, field):
    for name in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(ValueError, match=field):
        Topology.resolve(*given)


def test_train_refuses_a_bad_process_id_before_starting(tmp_path):
    out = run_script("train.py", ["--run-dir", str(tmp_path / "r"), "--coordinator",
                                  "localhost:12345", "--num-processes", "2", "--process-id", "5"])
    assert out.returncode == 2 and "--process-id must be in [0, 1]" in out.stderr
    assert not (tmp_path / "r").exists()


def test_a_failed_process_is_reported_by_its_error_lines_before_its_stack_trace():
    from grind_mjx.training.launch import failure_excerpt

    text = ("training on ['planar']\n"
            "F1221 12:00:00.100 client.h:77] Terminating process because the JAX distributed "
            "service detected fatal errors\n"
            + "    @     0x7f3783fe64ef  tsl::PThread::ThreadFn()\n" * 100)
    excerpt = failure_excerpt(text, tail_chars=200)
    assert "detected fatal errors" in excerpt and "training on" not in excerpt
    assert excerpt.endswith(text[-200:])
