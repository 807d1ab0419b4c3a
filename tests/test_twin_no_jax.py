"""The plain-MuJoCo twin runs without importing JAX, in a fresh interpreter."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_twin_does_not_import_jax():
    code = (
        "import sys, numpy as np\n"
        "from grind_mjx.twin.twin import Twin\n"
        "from grind_mjx.twin.cell import Cell\n"
        "from grind_mjx import policy_io\n"
        "tw = Twin(Cell.build('curved'))\n"
        "tr = tw.rollout(tw.sample_params(), np.zeros(10))\n"
        "assert len(tr['normal_force_n']) == 10\n"
        "from grind_mjx.control import classical\n"
        "from grind_mjx.evaluation import baselines\n"
        "f = baselines.run_episodes(tw.cell, lambda o, m: classical.none_act(o, m, tw.cfg, np),\n"
        "                           [tw.sample_params(), tw.sample_params()])\n"
        "assert f.shape == (2, tw.cfg.episode_steps)\n"
        "bad = [m for m in sys.modules if m == 'jax' or m.startswith(('jax.', 'jaxlib', 'flax', 'brax'))]\n"
        "assert not bad, bad\n"
        "print('ok')\n"
    )
    env = {**os.environ, "PYTHONPATH": ROOT}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")
