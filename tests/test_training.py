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

from conftest import SMALL_RUN as SMALL, train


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


def test_run_directory_contents(first_run):
    run_dir, _ = first_run
    for name in ("config.json", "progress.csv", "policy.npz", "policy.json", "summary.json",
                 "checkpoints", "tensorboard"):
        assert os.path.exists(os.path.join(run_dir, name)), name
    cfg = json.load(open(os.path.join(run_dir, "config.json")))
    assert cfg["config"]["ppo"]["num_envs"] == 64 and "brax" in cfg["versions"]
    assert any(f.startswith("events") for f in os.listdir(os.path.join(run_dir, "tensorboard")))


def test_same_seed_gives_identical_parameters(first_run, tmp_path, cache):
    run_dir, _ = first_run
    again = str(tmp_path / "b")
    out = train(SMALL + ["--run-dir", again], cache=cache)
    assert out.returncode == 0, out.stdout + out.stderr
    a = np.load(os.path.join(run_dir, "policy.npz"))
    b = np.load(os.path.join(again, "policy.npz"))
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k])


def test_export_matches_the_jax_policy(first_run):
    """An independent numpy implementation reproduces brax's deterministic action."""
    import jax
    import jax.numpy as jnp
    from brax.training.agents.ppo import checkpoint as ppo_checkpoint

    from grind_mjx import training
    from grind_mjx.train_config import RunConfig

    run_dir, _ = first_run
    policy = policy_io.load(os.path.join(run_dir, "policy.npz"))
    step = policy.meta["trained_env_steps"]
    params = ppo_checkpoint.load(os.path.join(run_dir, "checkpoints", f"{step:012d}"))
    act = training.deterministic_act(RunConfig())
    obs = observations_from_the_twin(episodes=5)  # 1000 observations the policy meets
    jax_actions = jax.vmap(lambda o: act(o, jnp.zeros(1), params[:2])[0])(jnp.asarray(obs))
    diff = np.max(np.abs(policy(obs) - np.asarray(jax_actions)))
    assert diff <= 1e-5, diff


def observations_from_the_twin(episodes: int) -> np.ndarray:
    from grind_mjx.cell import Cell
    from grind_mjx.twin import Twin

    twin = Twin(Cell.build("planar"), seed=1)
    rng = np.random.default_rng(1)
    return np.concatenate([twin.rollout(twin.sample_params(), rng.uniform(-1, 1, 200))["obs"]
                           for _ in range(episodes)]).astype(np.float32)


def test_resume_after_kill(first_run, tmp_path, cache):
    run_dir = str(tmp_path / "killed")
    proc = train(SMALL + ["--run-dir", run_dir], cache=cache, wait=False)
    ckpts = os.path.join(run_dir, "checkpoints")
    deadline = time.time() + 600
    while time.time() < deadline:
        done = [n for n in os.listdir(ckpts) if n.isdigit() and int(n) > 0] if os.path.isdir(
            ckpts) else []
        if done:
            break
        time.sleep(0.5)
    time.sleep(1.0)  # let the checkpoint finish writing
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = max(int(n) for n in os.listdir(ckpts) if n.isdigit())
    assert killed_at > 0 and not os.path.exists(os.path.join(run_dir, "policy.npz"))
    out = train(["--resume", run_dir], cache=cache)
    assert out.returncode == 0, out.stdout + out.stderr
    with open(os.path.join(run_dir, "progress.csv")) as f:
        steps = [int(r.split(",")[0]) for r in f.read().strip().splitlines()[1:]]
    resumed = steps[steps.index(killed_at) + 1:] if killed_at in steps else steps
    assert min(resumed) >= killed_at  # continued from the checkpoint, not from zero
    assert max(steps) >= 81920 and os.path.exists(os.path.join(run_dir, "policy.npz"))


@pytest.mark.parametrize("args, message", [
    (["--ppo.num_timesteps", "-5"], "ppo.num_timesteps"),
    (["--ppo.num_envs", "63"], "ppo.num_envs"),
    (["--ppo.nonsense", "1"], "unrecognized arguments"),
    (["--env.stiffness_range_n_per_m", "[0, 10]"], "stiffness_range_n_per_m"),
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
