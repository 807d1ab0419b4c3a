"""Training through the real command line: learning, determinism, resume, bad input, export.

All runs share one small config and a persistent compilation cache, so only the first run
compiles. On a 2-core machine train.py splits the CPU into two XLA devices, so every run here
is also a two-device run (brax splits the environments across them).
"""

import json
import os
import signal
import time

import numpy as np
import pytest

from grind_mjx import policy_io
from grind_mjx.training.checkpoints import VALIDATION_METRIC, RunCheckpoints
from grind_mjx.training.launch import same_networks

from conftest import ROOT, SMALL_RUN as SMALL, train


def with_flags(argv, flags):
    """A copy of a command line with some flags set (replaced, or appended if absent):
    {"--ppo.num_evals": "3"}."""
    out = list(argv)
    for flag, value in flags.items():
        if flag in out:
            out[out.index(flag) + 1] = value
        else:
            out += [flag, value]
    return out


def progress_rows(run_dir):
    """progress.csv as a list of dicts (floats)."""
    import csv

    with open(os.path.join(run_dir, "progress.csv")) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def test_short_run_learns(first_run):
    run_dir, stdout = first_run
    with open(os.path.join(run_dir, "progress.csv")) as f:
        rows = f.read().strip().splitlines()[1:]
    errors = [float(r.split(",")[-1]) for r in rows]
    assert errors[-1] < 0.3 * errors[0], errors  # validation |F - F_target| at least 3x lower
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    planar = summary["planar"]
    assert planar["ppo"]["mean_abs_err_n"] < 0.5 * planar["none"]["mean_abs_err_n"]
    for ctrl in ("ppo", "none", "pi"):
        assert set(planar[ctrl]) >= {"mean_abs_err_n", "rmse_n", "max_abs_err_n",
                                     "within_band_frac", "time_to_band_s"}
    assert "2 device(s)" in stdout or os.cpu_count() < 2


def test_summary_counts_the_steps_that_ran(first_run):
    run_dir, _ = first_run
    summary = json.load(open(os.path.join(run_dir, "summary.json")))
    last = int(progress_rows(run_dir)[-1]["step"])
    assert summary["trained_env_steps"] == last >= summary["requested_env_steps"] == 81920


def test_progress_times_each_step_when_reached_and_when_known(first_run):
    """The first validation runs beside training (training.FirstBesideTraining): its result is
    known after training reached its step, and the steps are reached in order."""
    rows = progress_rows(first_run[0])
    reached = [r["reached_s"] for r in rows]
    assert reached == sorted(reached) and reached[-1] > reached[0]
    assert all(r["reached_s"] <= r["elapsed_s"] for r in rows)
    assert all(r["steps_per_s"] > 0 for r in rows[1:])


def test_exported_policy_is_the_best_checkpoint(first_run):
    run_dir, _ = first_run
    rows = progress_rows(run_dir)
    best_row = max(rows, key=lambda r: r["eval_episode_reward"])
    policy = policy_io.load(os.path.join(run_dir, "policy.npz"))
    assert policy.meta["trained_env_steps"] == int(best_row["step"])
    ckpts = RunCheckpoints(run_dir, create=False)
    assert ckpts.steps() == [int(r["step"]) for r in rows]
    assert ckpts.best_step() == int(best_row["step"])
    assert ckpts.metrics(ckpts.best_step())[VALIDATION_METRIC] == best_row["eval_episode_reward"]
    # any checkpoint reads back as the export's arrays (how a user evaluates a checkpoint)
    from grind_mjx.evaluation import policy_config
    from grind_mjx.training.policy import policy_arrays
    from grind_mjx.training.run_config import RunConfig

    run_cfg = RunConfig(env=policy_config.saved_env_config(policy),
                        ppo=policy_config.trained_ppo_config(policy))
    weights, biases, mean, std = policy_arrays(run_cfg, ckpts.load(ckpts.best_step()))
    for got, want in zip([*weights, *biases, mean, std],
                         [*policy.weights, *policy.biases, policy.obs_mean, policy.obs_std]):
        np.testing.assert_array_equal(np.asarray(got, np.float64), want)


def test_run_directory_contents(first_run):
    run_dir, _ = first_run
    for name in ("config.json", "progress.csv", "policy.npz", "policy.json", "policy.onnx",
                 "summary.json", "checkpoints", "tensorboard"):
        assert os.path.exists(os.path.join(run_dir, name)), name
    cfg = json.load(open(os.path.join(run_dir, "config.json")))
    assert cfg["config"]["ppo"]["num_envs"] == 64 and "brax" in cfg["versions"]
    assert any(f.startswith("events") for f in os.listdir(os.path.join(run_dir, "tensorboard")))


def test_export_matches_the_jax_policy(first_run):
    """An independent numpy implementation reproduces brax's deterministic action."""
    import jax
    import jax.numpy as jnp
    from brax.training.agents.ppo import checkpoint as ppo_checkpoint

    from grind_mjx.training.checkpoints import PARAMS_ITEM
    from grind_mjx.training.policy import deterministic_act
    from grind_mjx.training.run_config import RunConfig

    run_dir, _ = first_run
    policy = policy_io.load(os.path.join(run_dir, "policy.npz"))
    step = policy.meta["trained_env_steps"]
    # brax's own loader reads the checkpoint's parameters item
    ckpts = RunCheckpoints(run_dir, create=False)
    params = ppo_checkpoint.load(os.path.join(ckpts.directory, f"{int(step):012d}", PARAMS_ITEM))
    act = deterministic_act(RunConfig())
    obs = observations_from_the_twin(episodes=5)  # 1000 observations the policy meets
    jax_actions = jax.vmap(lambda o: act(o, jnp.zeros(1), params[:2])[0])(jnp.asarray(obs))
    diff = np.max(np.abs(policy(obs) - np.asarray(jax_actions)))
    assert diff <= 1e-5, diff


def test_the_deploy_pages_numpy_code_computes_the_policys_dz(first_run, monkeypatch):
    """docs/deploy.md's stand-alone dz_m(wrench, path_dz_m), run on the default run's files, gives
    the numpy policy's action on the observation the environment builds (the history layout
    and the path preview)."""
    import re

    from grind_mjx import control
    from grind_mjx.task.config import CellConfig

    run_dir, _ = first_run
    with open(os.path.join(ROOT, "docs", "deploy.md")) as f:
        code = re.search(r"```python\n(import json, numpy as np\nz, meta = np.load\(\"policy.npz"
                         r"\"\).*?)```", f.read(), re.S).group(1)
    monkeypatch.chdir(run_dir)
    readme = {}
    exec(code, readme)
    policy = policy_io.load("policy.npz")
    cfg = CellConfig()
    assert policy.meta["observation"]["mode"] == cfg.observation_mode == "history"
    assert policy.meta["observation"]["sensor_delay_input"] is False
    h, p = cfg.history_length, cfg.path_preview_steps
    assert policy.meta["observation"]["path_preview_steps"] == p > 0
    wrenches, actions = np.zeros((h, 6)), np.zeros(h)
    rng = np.random.default_rng(0)
    for _ in range(2 * h):
        wrench = rng.normal(size=6) * [5, 5, 10, 0.1, 0.1, 0.1]
        path_dz_m = rng.normal(size=p + 1) * 1e-4  # the taught path's z moves
        reading = control.normalised_wrench(wrench[:3], wrench[3:], cfg, np)
        wrenches = control.push_newest(wrenches, reading, 1, np)
        action = policy(np.r_[wrenches.ravel(), actions, path_dz_m / cfg.dz_max_m])[0]
        actions = control.push_newest(actions, action, 0, np)
        assert abs(readme["dz_m"](wrench, path_dz_m) - action * cfg.dz_max_m) < 1e-12


def test_onnx_export_matches_numpy(first_run):
    """policy.onnx in ONNX Runtime gives the numpy policy's actions; its metadata the layout."""
    import onnxruntime

    run_dir, _ = first_run
    policy = policy_io.load(os.path.join(run_dir, "policy.npz"))
    session = onnxruntime.InferenceSession(os.path.join(run_dir, "policy.onnx"),
                                           providers=["CPUExecutionProvider"])
    obs = observations_from_the_twin(episodes=5)
    (onnx_actions,) = session.run(None, {policy_io.ONNX_INPUT: obs})
    assert onnx_actions.shape == (len(obs), 1)
    diff = np.max(np.abs(onnx_actions - policy(obs)))
    assert diff <= 1e-5, diff
    meta = session.get_modelmeta().custom_metadata_map
    assert json.loads(meta["observation"])["layout"] == policy.meta["observation"]["layout"]
    assert json.loads(meta["action"])["dz_max_m"] == policy.meta["action"]["dz_max_m"]


def observations_from_the_twin(episodes: int) -> np.ndarray:
    from grind_mjx.twin.cell import Cell
    from grind_mjx.twin.twin import Twin

    twin = Twin(Cell.build("planar"), seed=1)
    rng = np.random.default_rng(1)
    return np.concatenate([twin.rollout(twin.sample_params(), rng.uniform(-1, 1, 200))["obs"]
                           for _ in range(episodes)]).astype(np.float32)


def test_resume_after_kill_restores_weights_and_best(first_run, tmp_path, cache):
    """Same seed, same parameters, from cached programs; then kill -9 mid-run and --resume.

    The killed run is the first run's config with two of its three training epochs (the same
    compiled programs), so it loads every program from the cache, quietly, and its first
    checkpoint is the first run's at that step bit for bit. The resumed run continues from the
    newest complete checkpoint with its weights (its first validation, on the same fixed
    episodes, equals the metric stored with that checkpoint), and the export is the best
    checkpoint of the whole run, those before the kill included."""
    run_dir = str(tmp_path / "killed")
    cached_before = sorted(os.listdir(cache))
    two_epochs = with_flags(SMALL, {"--ppo.num_timesteps": "56320", "--ppo.num_evals": "3"})
    proc = train(two_epochs + ["--run-dir", run_dir], cache=cache, wait=False)
    ckpts = os.path.join(run_dir, "checkpoints")
    deadline = time.time() + 600
    while time.time() < deadline:
        done = [n for n in os.listdir(ckpts) if n.isdigit() and int(n) > 0] if os.path.isdir(
            ckpts) else []
        if done:
            break
        time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    log = proc.stdout.read()
    assert "cpu_aot_loader" not in log and "version compatibility" not in log, log
    saved = RunCheckpoints(run_dir, create=False)
    killed_at = saved.latest_step()
    stored_reward = saved.metrics(killed_at)[VALIDATION_METRIC]
    assert killed_at > 0 and not os.path.exists(os.path.join(run_dir, "policy.npz"))
    assert same_networks(run_dir, first_run[0], killed_at)  # the same seed's parameters
    out = train(["--resume", run_dir], cache=cache)
    assert out.returncode == 0, out.stdout + out.stderr
    assert cached_before and sorted(os.listdir(cache)) == cached_before  # nothing recompiled
    rows = progress_rows(run_dir)
    steps = [int(r["step"]) for r in rows]
    resumed = [r for r in rows if int(r["step"]) == killed_at][-1]
    assert resumed["eval_episode_reward"] == stored_reward  # the restored weights, exactly
    assert steps[steps.index(killed_at) + 1:] == sorted(steps[steps.index(killed_at) + 1:])
    assert max(steps) >= 56320 and os.path.exists(os.path.join(run_dir, "policy.npz"))
    best = max(rows, key=lambda r: r["eval_episode_reward"])
    policy = policy_io.load(os.path.join(run_dir, "policy.npz"))
    assert policy.meta["trained_env_steps"] == int(best["step"])


def test_resume_refuses_config_changes(first_run):
    run_dir, _ = first_run
    before = open(os.path.join(run_dir, "config.json")).read()
    out = train(["--resume", run_dir, "--env.target_force_n", "12", "--ppo.learning_rate", "1e-3"])
    assert out.returncode == 2, out.stderr
    assert "--env.target_force_n" in out.stderr and "--ppo.learning_rate" in out.stderr
    assert "--ppo.num_timesteps" in out.stderr  # says which one may be given
    assert open(os.path.join(run_dir, "config.json")).read() == before


def test_resume_of_a_finished_run_asks_to_extend_it(first_run):
    run_dir, _ = first_run
    out = train(["--resume", run_dir])
    assert out.returncode == 2 and "--ppo.num_timesteps" in out.stderr, out.stderr


def test_a_run_keeps_its_own_copy_of_the_users_map(tmp_path):
    """The height map is copied into the run directory and named relative to it, so the saved
    config still resolves after the run is moved and the original file is gone."""
    import dataclasses

    from grind_mjx.task.config import HeightmapConfig
    from grind_mjx.task.overrides import from_jsonable, to_jsonable, with_paths_relative_to
    from grind_mjx.training.run_config import PPOConfig, RunConfig
    from grind_mjx.training.run_dir import stage_user_files

    original = tmp_path / "maps" / "blade.NPY"
    original.parent.mkdir()
    np.save(tmp_path / "maps" / "blade.npy", np.outer(np.ones(20), np.linspace(0, 1, 30)))
    os.rename(tmp_path / "maps" / "blade.npy", original)
    cfg = RunConfig(ppo=PPOConfig(workpieces=("heightmap",)))
    cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, heightmap=HeightmapConfig(
        path=str(original), waypoints_xy_m=((-0.05, 0.0), (0.05, 0.0)))))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    saved = stage_user_files(cfg, str(run_dir))
    assert saved.env.heightmap.path == "part.npy"
    assert (run_dir / "part.npy").read_bytes() == original.read_bytes()
    assert stage_user_files(cfg, str(run_dir)).env.heightmap.path == "part.npy"  # idempotent
    stored = to_jsonable(saved.env)
    os.rename(run_dir, tmp_path / "moved")
    os.remove(original)
    restored = with_paths_relative_to(from_jsonable(type(saved.env), stored),
                                      str(tmp_path / "moved"))
    assert restored.heightmap.path == str(tmp_path / "moved" / "part.npy")
    from grind_mjx.twin.cell import Cell

    assert Cell.build("heightmap", restored).parts[0].grid_m.shape == (20, 30)
    assert stage_user_files(RunConfig(), str(tmp_path)) == RunConfig()  # built-in parts: nothing


KILLED_WRITER = """
import sys
import numpy as np
from grind_mjx.training.checkpoints import RunCheckpoints
from brax.training.acme import running_statistics
import jax

def params(size):
    norm = running_statistics.init_state(jax.ShapeDtypeStruct((6,), np.float32))
    return (norm, {"params": {"w": np.full((size,), 1.0, np.float32)}}, {"params": {}})

ckpts = RunCheckpoints(sys.argv[1])
ckpts.save(100, params(10), {"eval_episode_reward": -1.0})
print("first saved", flush=True)
ckpts.save(200, params(150_000_000), {"eval_episode_reward": 0.0})  # 600 MB: seconds to write
print("second saved", flush=True)
"""


def test_kill_during_a_checkpoint_write_keeps_the_last_complete_one(tmp_path):
    """kill -9 while orbax writes a checkpoint: the half-written one is never used, and a
    resume finds the newest complete checkpoint and its metrics."""
    import subprocess
    import sys

    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(run_dir)],
                            env={**os.environ, "PYTHONPATH": ROOT}, stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "first saved"
    root = run_dir / "checkpoints"
    deadline = time.time() + 120
    while time.time() < deadline and not any("tmp" in n for n in os.listdir(root)):
        time.sleep(0.01)
    writing = [n for n in os.listdir(root) if "tmp" in n]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert writing, "the second save finished before it could be killed"
    ckpts = RunCheckpoints(str(run_dir))  # what --resume opens
    assert ckpts.latest_step() == 100 and ckpts.best_step() == 100
    assert ckpts.metrics(100)[VALIDATION_METRIC] == -1.0
    params = ckpts.load(100)
    np.testing.assert_array_equal(params[1]["params"]["w"], np.ones(10, np.float32))
    assert not any("tmp" in n for n in os.listdir(root))  # the partial write was cleaned up


@pytest.mark.parametrize("args, message", [
    (["--ppo.num_timesteps", "-5"], "ppo.num_timesteps"),
    (["--ppo.num_envs", "63"], "ppo.num_envs"),
    (["--ppo.nonsense", "1"], "--ppo.nonsense"),
    (["--env.stiffness_range_n_per_m", "0", "10"], "stiffness_range_n_per_m"),
    (["--ppo.learning_rate", "fast"], "--ppo.learning_rate"),
    (["--env.robot.builtin", "kuka"], "robot.builtin must be one of"),
    (["--env.robot.base_pos_m", "2", "0", "0"], "robot.base_pos_m"),
    (["--ppo.export_metric", "best"], "ppo.export_metric must be one of"),
    (["--ppo.export_metric", "depth_cv"], "depth_cv\" needs env.removal.enabled"),
])
def test_bad_input_exits_2(tmp_path, args, message):
    out = train(args + ["--run-dir", str(tmp_path / "r")])
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert not os.path.exists(tmp_path / "r")


def test_existing_run_dir_is_not_overwritten(first_run):
    run_dir, _ = first_run
    before = os.path.getmtime(os.path.join(run_dir, "policy.npz"))
    out = train(SMALL + ["--run-dir", run_dir])
    assert out.returncode == 2 and "exists" in out.stderr
    assert os.path.getmtime(os.path.join(run_dir, "policy.npz")) == before


def test_resume_of_missing_or_corrupt_dir(tmp_path):
    out = train(["--resume", str(tmp_path / "nothing")])
    assert out.returncode == 2 and "no run directory" in out.stderr
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text("{not json")
    out = train(["--resume", str(bad)])
    assert out.returncode == 2 and "corrupt" in out.stderr
    assert (bad / "config.json").read_text() == "{not json"
