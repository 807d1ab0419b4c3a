"""evaluate.py --compare-policy: a second policy on the same episodes, reading its own
observation (twin only, no training: the policies are written here)."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT, write_policy
from grind_mjx import policy_io
from grind_mjx.control.classical import COMPARED
from grind_mjx.evaluation import compared_policy, twin_eval
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import flat_fields
from grind_mjx.training import presets

REMOVAL_CELL = presets.get("removal").configs()[0]
"""The removal preset's cell: removal on, the force for the depth in a 42-number observation."""


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    root = tmp_path_factory.mktemp("policies")
    return {"removal": write_policy(root / "removal", REMOVAL_CELL, 0.05),
            "zero_force": write_policy(root / "zero_force", CellConfig(), 0.0)}


def evaluate(policies, compare, out):
    return twin_eval.evaluate(policies["removal"], str(out), episodes=1, sweep=[2000.0],
                              sweep_episodes_per_point=1, mjx=False,
                              compare_policy=policies[compare], log=lambda *_: None)


def test_a_policy_compared_with_itself_scores_as_itself(policies, tmp_path):
    """Same episodes, same sensor noise, same cell: every figure, depth included, equal."""
    report = evaluate(policies, "removal", tmp_path / "o")
    planar = report["scenarios"]["planar"]
    assert "removal" in planar["ppo"] and planar[COMPARED] == planar["ppo"]
    (row,) = report["sweep"]
    assert row[COMPARED] == row["ppo"]
    assert report["compared_policy"] == os.path.abspath(policies["removal"])
    assert "| compared |" in (tmp_path / "o" / "report.md").read_text()


def test_a_force_policy_reads_its_own_observation_on_the_removal_episodes(policies, tmp_path):
    """A policy of the default cell's 59-number observation beside the removal policy's 42:
    it runs in the removal cell with its own observation, and, acting 0 always, it grinds
    exactly what no control grinds on the same episodes."""
    report = evaluate(policies, "zero_force", tmp_path / "o")
    for rows in (report["scenarios"]["planar"], report["sweep"][0]):
        assert rows[COMPARED] == rows["none"]
        assert rows[COMPARED]["removal"]["volume_mm3"] > 0
    cells = {"planar": twin_eval.evaluated_cells(policy_io.load(policies["removal"]),
                                                 REMOVAL_CELL)["planar"]}
    compared = compared_policy.load(policies["zero_force"], cells).cells["planar"].cfg
    assert (REMOVAL_CELL.observation_size, compared.observation_size) == (43, 59)
    theirs, ours, default = (flat_fields(c) for c in (compared, REMOVAL_CELL, CellConfig()))
    for name in theirs:
        own = name in compared_policy.INTERFACE_FIELDS
        assert theirs[name] == (default if own else ours)[name], name


def test_a_missing_compared_policy_exits_2_before_anything_is_written(policies, tmp_path):
    out = subprocess.run([sys.executable, os.path.join(ROOT, "evaluate.py"), "--policy",
                          policies["removal"], "--out", str(tmp_path / "o"), "--no-mjx",
                          "--compare-policy", str(tmp_path / "none.npz")],
                         capture_output=True, text=True, cwd=ROOT, timeout=300,
                         env={**os.environ, "PYTHONPATH": ROOT})
    assert out.returncode == 2 and "--compare-policy: no such file" in out.stderr, out.stderr
    assert not os.path.exists(tmp_path / "o")
