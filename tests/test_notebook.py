"""The walkthrough notebook runs top to bottom on small settings (nbclient)."""

import os

import nbformat
from nbclient import NotebookClient

from conftest import ROOT


def test_walkthrough_notebook_runs(tmp_path, cache, monkeypatch):
    monkeypatch.setenv("GRIND_MJX_CACHE", cache)
    monkeypatch.setenv("GRIND_MJX_NOTEBOOK_RUN_DIR", str(tmp_path / "run"))
    monkeypatch.setenv("PYTHONPATH", ROOT)
    nb = nbformat.read(os.path.join(ROOT, "notebooks", "walkthrough.ipynb"), as_version=4)
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert os.path.exists(tmp_path / "run" / "policy.npz")
    assert os.path.exists(tmp_path / "run" / "eval" / "report.json")
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                      for o in c.get("outputs", []))
    assert "max |F - F_target| without control" in outputs
