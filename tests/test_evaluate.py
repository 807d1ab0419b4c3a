"""evaluate.py on a freshly trained policy: report schema, export check, sim2sim, sweep, errors."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, run_script
from grind_mjx.task import metrics


@pytest.fixture(scope="module")
def report(first_run, tmp_path_factory, cache):
    run_dir, _ = first_run
    out_dir = str(tmp_path_factory.mktemp("eval") / "out")
    out = run_script("evaluate.py", ["--policy", os.path.join(run_dir, "policy.npz"), "--out",
                                     out_dir, "--episodes", "3", "--sweep-stiffness", "500",
                                     "2000", "12000", "--sweep-episodes", "2",
                                     "--workpieces", "planar", "curved",
                                     "--pi-gains", "0.05", "0.4", "--sensor-delays", "0", "2",
                                     "--log-mcap"],
                     cache=cache)
    assert out.returncode == 0, out.stdout + out.stderr
    with open(os.path.join(out_dir, "report.json")) as f:
        return json.load(f), out_dir


def test_report_schema(report):
    rep, out_dir = report
    for wp in ("planar", "curved"):
        for ctrl in ("none", "pi", "scheduled_pi", "ppo"):
            assert set(rep["scenarios"][wp][ctrl]) >= set(metrics.METRIC_KEYS
                                                          + metrics.COMMAND_RATE_KEYS)
        # how smooth the press is: no control never moves dz; the PI acts on every reading
        assert rep["scenarios"][wp]["none"]["mean_abs_ddz_um"] == 0.0
        assert rep["scenarios"][wp]["pi"]["mean_abs_ddz_um"] > 0.1
        # the same episodes in MJX and in the twin: PPO's mean error within 20 %
        assert rep["sim2sim"][wp]["mean_abs_err_rel_gap"] <= 0.20, rep["sim2sim"][wp]
    assert rep["pi_gains"] == {"kp": 0.05, "ki": 0.4}
    assert rep["export_check"]["max_abs_action_diff"] <= 1e-5
    assert rep["export_check"]["observations"] >= 1000
    latency = rep["inference_latency_us"]
    for figures in (latency, latency["reference"], latency["onnxruntime"]):
        assert 0 < figures["median"] <= figures["p99"]
    engines = {(r["engine"], r["stiffness_n_per_m"]) for r in rep["sweep"]}
    assert rep["sweep_engine"] == "twin"  # every point in the twin, the default
    assert {("twin", 500.0), ("twin", 2000.0), ("twin", 12000.0)} <= engines
    for r in rep["sweep"]:  # the twin's rows say how smooth the press was, too
        assert ("mean_abs_ddz_um" in r["ppo"]) == (r["engine"] == "twin"), r
    # the ends and the nominal point confirmed in MJX
    assert {("mjx", 500.0), ("mjx", 2000.0), ("mjx", 12000.0)} <= engines
    for name in ("report.md", "force_traces_planar.png", "force_traces_curved.png",
                 "sweep.png"):
        assert os.path.exists(os.path.join(out_dir, name)), name


def test_the_mcap_log_holds_each_controllers_first_episode(report):
    from grind_mjx.evaluation import mcap_log

    rep, out_dir = report
    log = mcap_log.read_log(os.path.join(out_dir, "episodes.mcap"))
    for wp in ("planar", "curved"):
        for controller in ("none", "pi", "scheduled_pi", "ppo"):
            control = log[f"/{wp}/{controller}/control"]
            assert len(control["normal_force_n"]) == len(log[f"/{wp}/{controller}/wrench_raw"]
                                                         ["force"]) > 0
            np.testing.assert_allclose(control["normal_force_n"] - control["force_error_n"],
                                       control["target_force_n"], atol=1e-9)
        assert f"/{wp}/ppo/depth" in log  # removal is on by default


def test_mjx_reports_the_depth_it_ground_as_the_twin_does(report):
    """With removal on (evaluate.py's default) the MJX child computes each controller's
    removal figures from its own grids, for the sim2sim table and for every MJX sweep row;
    on the same episodes MJX's mean depth is the twin's within 5 %."""
    rep, _ = report
    for wp in ("planar", "curved"):
        for c in ("none", "pi", "scheduled_pi", "ppo"):
            sim = rep["sim2sim"][wp][c]
            assert set(sim["mjx"]["removal"]) == set(rep["scenarios"][wp][c]["removal"])
            assert sim["rel_gap"]["depth_mean_um"] <= 0.05, (wp, c, sim["rel_gap"])
        rows = {(r["engine"], r["stiffness_n_per_m"]): r for r in rep["sweep"]
                if r["workpiece"] == wp}
        for (engine, k), row in rows.items():
            if engine != "mjx":
                continue
            twin = rows[("twin", k)]  # the confirmed points run in both, on the same episodes
            for c in ("none", "pi", "scheduled_pi", "ppo"):
                if row[c]["terminated_frac"] or twin[c]["terminated_frac"]:
                    continue  # the two engines may end such an episode a period apart
                mjx_depth = row[c]["removal"]["depth_mean_um"]
                twin_depth = twin[c]["removal"]["depth_mean_um"]
                assert abs(mjx_depth - twin_depth) <= 0.05 * twin_depth, (wp, k, c)


def test_delay_table_runs_every_controller_at_each_delay(report):
    rep, out_dir = report
    rows = {(r["workpiece"], r["delay_steps"]): r for r in rep["sensor_delay"]}
    assert set(rows) == {(w, d) for w in ("planar", "curved") for d in (0, 2)}
    for (wp, d), row in rows.items():
        assert set(row) >= {"none", "pi", "scheduled_pi", "ppo"}
    # no control does not read the sensor: its force is the same whatever the delay
    for wp in ("planar", "curved"):
        assert rows[(wp, 0)]["none"] == rows[(wp, 2)]["none"]
        assert rows[(wp, 0)]["pi"] != rows[(wp, 2)]["pi"]  # PI does, and is slowed
    with open(os.path.join(out_dir, "report.md")) as f:
        assert "## Sensor delay" in f.read()


def test_policy_beats_no_control_in_the_twin(report):
    rep, _ = report
    for wp in ("planar", "curved"):
        s = rep["scenarios"][wp]
        assert s["ppo"]["mean_abs_err_n"] < 0.5 * s["none"]["mean_abs_err_n"], s


def test_mjx_and_twin_sweeps_agree(report):
    rep, _ = report
    rows = {(r["workpiece"], r["engine"], r["stiffness_n_per_m"]): r for r in rep["sweep"]}
    for (wp, engine, k), row in rows.items():
        if engine == "twin":
            mjx_row = rows[(wp, "mjx", k)]
            for ctrl in ("none", "ppo"):
                a, b = row[ctrl]["mean_abs_err_n"], mjx_row[ctrl]["mean_abs_err_n"]
                assert abs(a - b) <= 0.2 * max(a, b) + 0.05, (wp, k, ctrl, a, b)


def test_twin_evaluation_imports_no_jax(first_run, tmp_path):
    run_dir, _ = first_run
    code = (
        "import sys\n"
        "from grind_mjx.evaluation import twin_eval\n"
        f"twin_eval.evaluate({os.path.join(run_dir, 'policy.npz')!r}, {str(tmp_path / 'e')!r},"
        " episodes=1, workpieces=['planar'], mjx=False, log=lambda s: None)\n"
        "bad = [m for m in sys.modules if m == 'jax' or m.startswith(('jax.', 'jaxlib', 'brax'))]\n"
        "assert not bad, bad\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": ROOT}, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr


def test_scoring_and_workpieces_come_from_the_policy(tmp_path, first_run):
    """Without flags, evaluate.py scores with the policy's own band and settling time and
    evaluates on the workpieces it was trained on (here the policy says: curved only)."""
    def rescore(bad):
        meta = json.loads((bad / "policy.json").read_text())
        meta["ppo_config"].update(band_n=0.35, settle_s=1.0, workpieces=["curved"])
        (bad / "policy.json").write_text(json.dumps(meta))

    path = _bad_policy(tmp_path, first_run, rescore)
    out = run_script("evaluate.py", ["--policy", path, "--out", str(tmp_path / "o"), "--no-mjx",
                                     "--episodes", "1"])
    assert out.returncode == 0, out.stderr
    rep = json.load(open(tmp_path / "o" / "report.json"))
    assert (rep["band_n"], rep["settle_s"]) == (0.35, 1.0)
    assert list(rep["scenarios"]) == ["curved"]


def test_a_raster_of_passes_is_judged_over_the_ground_area(tmp_path, first_run):
    run_dir, _ = first_run
    out = run_script("evaluate.py", ["--policy", os.path.join(run_dir, "policy.npz"), "--out",
                                     str(tmp_path / "o"), "--no-mjx", "--episodes", "1",
                                     "--passes", "3", "--stepover", "2.5"])
    assert out.returncode == 0, out.stderr
    raster = json.load(open(tmp_path / "o" / "raster.json"))
    for controller in ("none", "pi", "scheduled_pi", "ppo"):
        row = raster["planar"][controller]
        assert row["passes"] == 3 and row["stepover_mm"] == pytest.approx(2.5)
        assert len(row["pass_volume_mm3"]) == 3 and row["depth_cv"] > 0
    assert (tmp_path / "o" / "raster_planar.png").stat().st_size > 10_000


def test_a_moved_heightmap_policy_stays_evaluable(tmp_path, first_run):
    """A policy whose config names its height map relative to its own folder (as a run
    writes it) is evaluated on that map after the folder is moved."""
    def on_a_users_part(bad):
        np.save(bad / "part.npy", np.outer(np.ones(24), np.cos(np.linspace(-1, 1, 40))))
        meta = json.loads((bad / "policy.json").read_text())
        meta["env_config"]["heightmap"].update(path="part.npy",
                                               waypoints_xy_m=[[-0.05, 0.0], [0.05, 0.0]])
        meta["ppo_config"]["workpieces"] = ["heightmap"]
        (bad / "policy.json").write_text(json.dumps(meta))

    path = _bad_policy(tmp_path, first_run, on_a_users_part)
    moved = tmp_path / "elsewhere"
    os.rename(os.path.dirname(path), moved)
    out = run_script("evaluate.py", ["--policy", str(moved / "policy.npz"), "--out",
                                     str(tmp_path / "o"), "--no-mjx", "--episodes", "1"])
    assert out.returncode == 0, out.stderr
    rep = json.load(open(tmp_path / "o" / "report.json"))
    assert list(rep["scenarios"]) == ["heightmap"]
    assert rep["env_config"]["heightmap"]["path"] == str(moved / "part.npy")


def _bad_policy(tmp_path, first_run, mutate):
    run_dir, _ = first_run
    bad = tmp_path / "bad"
    bad.mkdir()
    shutil.copy(os.path.join(run_dir, "policy.json"), bad / "policy.json")
    shutil.copy(os.path.join(run_dir, "policy.npz"), bad / "policy.npz")
    mutate(bad)
    return str(bad / "policy.npz")


def _wrong_shapes(bad):
    arrays = dict(np.load(bad / "policy.npz"))
    arrays["w1"] = arrays["w1"][:, :5]
    np.savez(bad / "policy.npz", **arrays)


@pytest.mark.parametrize("mutate, message", [
    (lambda bad: (bad / "policy.npz").write_bytes(b"not an archive"), "not a readable .npz"),
    (lambda bad: (bad / "policy.json").write_text('{"format": "something else"}'),
     "not a grind_mjx policy"),
    (_wrong_shapes, "layer 1 has shapes"),
])
def test_bad_policy_files_exit_2(tmp_path, first_run, mutate, message):
    path = _bad_policy(tmp_path, first_run, mutate)
    out = run_script("evaluate.py", ["--policy", path, "--out", str(tmp_path / "o"),
                                     "--no-mjx", "--episodes", "1"])
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert not os.path.exists(tmp_path / "o")


@pytest.mark.parametrize("args, message", [
    (["--policy", "/nonexistent/policy.npz"], "no such file"),
    (["--sweep-stiffness", "300", "-5"], "finite and > 0"),
    (["--sweep-stiffness", "300", "nan"], "finite and > 0"),
    (["--env.observation_mode", "extended"], "trained on the 'history' observation"),
    (["--pi-gains", "0.1", "nan"], "--pi-gains"),
    (["--pi-gains", "-0.1", "0.5"], "--pi-gains"),
    (["--sensor-delays", "0", "9"], "--sensor-delays must be whole control periods in [0, 4]"),
    (["--sweep-engine", "gpu"], "--sweep-engine"),
    (["--passes", "0"], "--passes must be >= 1"),
    (["--stepover", "2"], "--stepover needs --passes"),
    (["--passes", "40", "--stepover", "5"], "leaves the part"),
    (["--passes", "2", "--removal", "off"], "needs removal on"),
])
def test_bad_arguments_exit_2(tmp_path, first_run, args, message):
    run_dir, _ = first_run
    base = ["--policy", os.path.join(run_dir, "policy.npz")] if "--policy" not in args else []
    out = run_script("evaluate.py", base + args + ["--out", str(tmp_path / "o"), "--no-mjx"])
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert not os.path.exists(tmp_path / "o")
