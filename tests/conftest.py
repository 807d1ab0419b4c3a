"""Shared, module-independent fixtures. Compiled MJX programs are expensive on 2 cores
(15-40 s each), so each is built once per test run and shared."""

import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from grind_mjx import runtime  # noqa: E402

runtime.set_xla_flags()  # before anything imports JAX
from grind_mjx.twin.cell import Cell  # noqa: E402

QUIET = dict(sensor_noise_std_n=0.0, sensor_bias_range_n=0.0)
"""Overrides that turn sensor noise off, so two engines can be compared sample by sample."""

CALIBRATION_TOLERANCE = 0.04
"""Allowed relative error of force / indentation against the set stiffness (N/m). Measured
(2026-12-15, twin, the contact plate): +0.0 % at 300, -0.2 % at 3,000, -2.0 % at 30,000 N/m;
the contact's own compliance in series is what takes the stiff end below (assets/README.md)."""


PATH_PREVIEW_STEPS = 2
"""The shared MJX cells' path preview (`env.path_preview_steps`), so that MJX and the twin are
compared on it too."""

MIXED_PARTS = ("planar", "curved", "procedural", "heightmap")
"""The parts of the one MJX cell the suite compiles: every kind of surface in one program."""


def blade_map() -> np.ndarray:
    """A blade-like height map, 161 x 81 cells over 0.16 x 0.08 m: a cambered, twisted section
    with a leading-edge ridge and machining waviness (0.05 mm), scaled to 12 mm of relief."""
    x = np.linspace(-1.0, 1.0, 161)[None, :]
    y = np.linspace(-1.0, 1.0, 81)[:, None]
    camber = 1.0 - (y - 0.15 * x) ** 2  # a crown whose crest line twists along the blade
    ridge = 0.3 * np.exp(-((y + 0.7) / 0.25) ** 2)  # a thicker leading edge
    waviness = 0.004 * np.sin(40.0 * x + 3.0 * y)
    return camber + ridge + waviness


@pytest.fixture(scope="session")
def blade_part(tmp_path_factory):
    """HeightmapConfig of `blade_map` (an .npy file, 12 mm of relief) with a path along it."""
    from grind_mjx import HeightmapConfig

    path = tmp_path_factory.mktemp("parts") / "blade.npy"
    np.save(path, blade_map())
    return HeightmapConfig(path=str(path), extent_x_m=0.16, extent_y_m=0.08,
                           height_range_m=0.012,
                           waypoints_xy_m=((-0.055, 0.0), (-0.01, 0.01), (0.035, -0.005),
                                           (0.06, 0.0)))


@pytest.fixture(scope="session")
def quiet_cells(blade_part):
    """Noise-free one-part cells for the twin, and the one MJX cell of every part ("mixed"),
    their observations ending with PATH_PREVIEW_STEPS + 1 numbers of path preview."""
    cells = {wp: Cell.build(wp, heightmap=blade_part, path_preview_steps=PATH_PREVIEW_STEPS,
                            **QUIET) for wp in MIXED_PARTS}
    cells["mixed"] = Cell.build(parts=MIXED_PARTS, heightmap=blade_part,
                                path_preview_steps=PATH_PREVIEW_STEPS, **QUIET)
    return cells


@pytest.fixture(scope="session")
def ur_cells():
    """Noise-free one-part cells of the planar and curved parts on the UR5e-class arm."""
    return {wp: Cell.build(wp, **{"robot.builtin": "ur5e"}, **QUIET)
            for wp in ("planar", "curved")}


RANDOM_ARM = {"robot.servo_gain_scale_range": (0.5, 2.0),
              "robot.joint_damping_scale_range": (0.5, 4.0)}
"""Arm randomisation on: each episode draws its servo gains and joint damping in these ranges."""


def removal_on(**fields):
    """Overrides that turn material removal on, with `fields` of `removal.*` set."""
    return {"removal.enabled": True, **{f"removal.{k}": v for k, v in fields.items()}}


UR_APPROACH_M_PER_S = 0.0125
"""The guarded approach of `ur_removal_rollout`'s cell (m/s): a pass that starts off the part
lands in both engines alike."""


@pytest.fixture(scope="session")
def ur_removal_rollout(blade_part):
    """(cell, jit(vmap(rollout))) of one noise-free cell of every part on the UR5e-class arm,
    randomised, with removal on, the force scheduled for the depth, the part's normal and the
    force's error to the force for the depth observed, and a guarded approach: one compiled
    program serves the UR arm's check against plain MuJoCo and the removal grid's and the
    observation's checks against the twin (each compile costs about a minute)."""
    import jax

    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout

    cell = Cell.build(parts=MIXED_PARTS, heightmap=blade_part, **{"robot.builtin": "ur5e"},
                      **RANDOM_ARM, **removal_on(schedule_force=True), **QUIET,
                      observe_part_normal=True, observe_depth_force_error=True,
                      approach_speed_m_per_s=UR_APPROACH_M_PER_S)
    return cell, jax.jit(jax.vmap(make_rollout(GrindEnv(cell))))


TOOL_FOLLOWS = dict(tool_axis="normal", tool_mass_error_range_kg=(-0.02, 0.02),
                    tool_com_error_m=0.003, fixture_tilt_range_deg=0.5,
                    fixture_shift_range_m=0.001)
"""The tool along the part's normal, with an error in the compensation's tool estimate and in
the part's fixture: every episode of `follow_rollout`'s cell carries all four fields."""


@pytest.fixture(scope="session")
def follow_rollout():
    """(cell, jit(vmap(rollout))) of one noise-free cell of the ridge and the curved part with
    the tool along the normal (`TOOL_FOLLOWS`) and removal on: one compiled program serves the
    tool's, the compensation's, the fixture's and removal's checks against the twin."""
    import jax

    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout

    cell = Cell.build(parts=("ridge", "curved"), **TOOL_FOLLOWS, **removal_on(), **QUIET)
    return cell, jax.jit(jax.vmap(make_rollout(GrindEnv(cell))))


@pytest.fixture(scope="session")
def arm_cells(quiet_cells, ur_cells):
    """Built-in arm -> its noise-free one-part cells."""
    return {"panda": quiet_cells, "ur5e": ur_cells}


@pytest.fixture(scope="session")
def mixed_rollout(quiet_cells):
    """(env, jit(vmap(rollout))) of the mixed cell over batches of 3 episodes, compiled once."""
    import jax

    from grind_mjx.mjx.env import GrindEnv
    from grind_mjx.mjx.rollout import make_rollout

    env = GrindEnv(quiet_cells["mixed"])
    return env, jax.jit(jax.vmap(make_rollout(env)))


WRAPPED_BATCH = 16
"""Environments of the training-wrapped mixed env's one compiled reset and step."""


@pytest.fixture(scope="session")
def wrapped_mixed(mixed_rollout):
    """(env, wrapped, jit(reset), jit(step)): the mixed env wrapped as training wraps it, with
    3-step episodes, over WRAPPED_BATCH environments, and the privileged critic's observation
    (`ppo.privileged_critic`, the adaptive preset's: the outermost wrappers are the same
    either way, and one compiled program serves both kinds of test)."""
    import jax

    from grind_mjx.mjx.wrappers import wrap_for_training

    env, _ = mixed_rollout
    wrapped = wrap_for_training(env, episode_length=3, privileged_critic=True)
    return env, wrapped, jax.jit(wrapped.reset), jax.jit(wrapped.step)


@pytest.fixture(scope="session")
def batched_rollouts(mixed_rollout):
    """Per built-in workpiece: (env, rollout) on that part of the one compiled mixed program."""
    env, rollout = mixed_rollout

    def on_part(name):
        index = env.cell.part_index(name)

        def run(params, actions, keys):
            return rollout(params._replace(part=np.full_like(params.part, index)), actions, keys)

        return run

    return {wp: (env, on_part(wp)) for wp in ("planar", "curved")}


def stack_params(params_list):
    """EpisodeParams of scalars -> one EpisodeParams of (B,) arrays, as MJX takes them."""
    from grind_mjx import control

    return control.stack_params(params_list, np.float32)


def reference_path(cell, part=0):
    """The taught path of part index `part` of `cell`, without relief (numpy)."""
    from grind_mjx import control

    return control.episode_path(cell.consts, control.nominal_params(part), np)


# ---------------------------------------------------------------------------------------------
# THE FAST TIER: `-m "not slow"` leaves out every test that compiles MJX or trains

SLOW_FIXTURES = {"mixed_rollout", "wrapped_mixed", "batched_rollouts", "first_run",
                 "ur_removal_rollout", "follow_rollout"}
"""Fixtures that compile an MJX program or run a training: a test using one is slow."""
SLOW_MODULES = {"test_multiprocess", "test_notebook", "test_api_heightmap"}
"""Modules whose every test compiles MJX or runs a training; tests elsewhere that do are marked
`@pytest.mark.slow` themselves."""


SHARED_PROGRAMS = {"trained": ({"first_run"}, {"test_notebook"}),
                   "two_processes": (set(), {"test_multiprocess"}),
                   "mixed": ({"mixed_rollout", "wrapped_mixed", "batched_rollouts"}, set()),
                   "ur_removal": ({"ur_removal_rollout"}, set()),
                   "follow": ({"follow_rollout"}, set())}
"""Groups of tests that share an expensive fixture (built once per test run) or the compilation
cache its training run filled: (fixtures, modules) per group. With pytest-xdist (`-n 2`, the
README's command) each group runs in one worker, so its fixture is built once (the notebook
loads the first run's programs from that worker's cache); the other tests go wherever a worker
is free. The two-process run asks for the first run only at its end, so it can run on the
other worker (`first_run`)."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rpartition(".")[2]
        fixtures = set(getattr(item, "fixturenames", ()))
        if module in SLOW_MODULES or SLOW_FIXTURES & fixtures:
            item.add_marker(pytest.mark.slow)
        for group, (shared, modules) in SHARED_PROGRAMS.items():
            if shared & fixtures or module in modules:
                item.add_marker(pytest.mark.xdist_group(group))
                break


# ---------------------------------------------------------------------------------------------
# A SMALL TRAINING RUN THROUGH THE COMMAND LINE, shared by the training and evaluation tests

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SMALL_RUN = ["--preset", "smoke", "--no-plots"]
"""The "smoke" preset: planar and curved, 82k steps, 64 envs (grind_mjx/training/presets.py)."""


def run_script(script, args, timeout=900, cache=None, wait=True):
    """Runs train.py or evaluate.py in a fresh interpreter (as a user would)."""
    env = {**os.environ, "PYTHONPATH": ROOT}
    if cache:
        env["GRIND_MJX_CACHE"] = cache
    cmd = [sys.executable, os.path.join(ROOT, script), *args]
    if not wait:
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    return subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def train(args, timeout=900, cache=None, wait=True):
    return run_script("train.py", args, timeout, cache, wait)


# Every script the suite starts shares one fresh persistent compilation cache, never the
# user's own (~/.cache/grind_mjx), so a run of the suite neither reads nor fills it.
os.environ["GRIND_MJX_CACHE"] = tempfile.mkdtemp(prefix="grind_mjx_test_cache_")


@pytest.fixture(scope="session")
def cache():
    """The persistent compilation cache shared by every script the suite runs."""
    return os.environ["GRIND_MJX_CACHE"]


@pytest.fixture(scope="session")
def first_run(tmp_path_factory, cache):
    """(run_dir, stdout) of one small training run (planar and curved, 82k steps, about 2-4
    minutes), trained once per test run even across xdist's workers: the first worker to ask
    trains it under a lock in the directory the workers share, a later one waits and reads
    where it went. So a test that needs the run only at its end (the two-process run's) can
    run on the other worker beside the tests that need it from the start."""
    import fcntl
    import json

    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent  # this test run's, above every worker's own
    record = shared / "first_run.json"
    with open(shared / "first_run.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if record.exists():
            done = json.loads(record.read_text())
            return done["run_dir"], done["stdout"]
        run_dir = str(tmp_path_factory.mktemp("runs") / "a")
        out = train(SMALL_RUN + ["--run-dir", run_dir], cache=cache)
        assert out.returncode == 0, out.stdout + out.stderr
        record.write_text(json.dumps({"run_dir": run_dir, "stdout": out.stdout}))
        return run_dir, out.stdout


# ---------------------------------------------------------------------------------------------
# A POLICY WRITTEN WITHOUT TRAINING, for the tests that need one file of a given observation

def write_policy(directory, cfg, weight_scale: float, seed: int = 0) -> str:
    """A policy.npz for `cfg`'s observation, hidden layer 16, weights N(0, weight_scale)
    (0: it always acts 0, as no control does), trained on planar as its config says."""
    import dataclasses

    from grind_mjx import policy_io
    from grind_mjx.task.overrides import to_jsonable
    from grind_mjx.training.run_config import PPOConfig

    rng = np.random.default_rng(seed)
    sizes = [cfg.observation_size, 16, 2]
    weights = [rng.normal(0.0, weight_scale, (a, b)) for a, b in zip(sizes[:-1], sizes[1:])]
    meta = {"observation_size": cfg.observation_size, "action_size": 1,
            "observation": {"mode": cfg.observation_mode}, "env_config": to_jsonable(cfg),
            "ppo_config": to_jsonable(dataclasses.replace(PPOConfig(), workpieces=("planar",)))}
    os.makedirs(directory)
    return policy_io.save(str(directory), weights, [np.zeros(b) for b in sizes[1:]], None,
                          None, meta)[0]
