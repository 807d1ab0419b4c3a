"""Stable-Baselines3's PPO on the twin: the serial tool the default run is measured against.

SB3 needs PyTorch, which this project does not; give it a virtual environment of its own:

    python3.11 -m venv .venv-sb3
    .venv-sb3/bin/pip install "stable-baselines3==2.9.2" gymnasium "mujoco==4.0.1" "numpy>=2,<3"
    PYTHONPATH=. .venv-sb3/bin/python bench/sb3_baseline.py [--observation history|paper]

The task is the default run's (planar and curved, `CellConfig()`, 200-step episodes, the same
reward); "history" is its observation, "paper" the 6 normalised wrench components. SB3's best
setup here: `--envs` subprocess environments, 10 passes per batch, a step size falling
linearly from 3e-4 to 0, VecNormalize, and the paper's actor and critic widths. Every
`--eval-every` steps the deterministic policy is scored as evaluate.py scores its first
episode set; training stops once both parts are within 0.2 N, or at the budget.
"""

import sys
import time
from typing import List

T0 = time.time()  # the command's start: SB3's time counts from here, imports included

import common
from page import read, n3, duration, thousands, table, each

ABOUT = common.About("Stable-Baselines3 on the twin", "Stable-Baselines3's PPO on the twin to the "
                     "0.2 N band, beside the default run",
                     command="python bench/sb3_baseline.py --observation history --budget-min 30",
                     minutes=32, results="sb3")

PARTS = ("planar", "curved")
BAND_N = 0.2
SETTLE_S = 0.5
EVAL_EPISODES = 32
HIDDEN = [256, 128, 128, 128]
STEPS_PER_BATCH = 8192
"""Environment steps collected per PPO update, over all environments."""


def cell_overrides(observation: str) -> dict:
    """The default run's cell with the chosen observation."""
    return {} if observation == "history" else {"observation_mode": "paper",
                                                "path_preview_steps": 0}


def twin_task_class():
    """TwinTask, defined once gymnasium is imported (it lives in the SB3 environment only)."""
    import gymnasium as gym
    import numpy as np

    from grind_mjx.twin.cell import Cell
    from grind_mjx.twin.twin import Twin

    class TwinTask(gym.Env):
        """The default run's training task as a gymnasium environment: one twin of the planar and
        curved cell, a part drawn at every reset from the cell's mix."""

        def __init__(self, observation: str, seed: int):
            self.cell = Cell.build(parts=PARTS, **cell_overrides(observation))
            self.twin = Twin(self.cell, seed=seed)
            n = self.cell.cfg.observation_size
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self.twin.reset().astype(np.float32), {}

        def step(self, action):
            obs, reward, done, _ = self.twin.step(float(np.clip(action[0], -1.0, 1.0)))
            timed_out = int(self.twin.state.step) >= self.cell.cfg.episode_steps
            return obs.astype(np.float32), reward, done and not timed_out, done and timed_out, {}

    return TwinTask


def error_per_part(model, normaliser, eval_cells, eval_sets) -> dict:
    """Mean |F - F_target| after settling (N) of the deterministic policy on each part."""
    import numpy as np

    from grind_mjx.evaluation import baselines
    from grind_mjx.task import metrics

    def act(obs, memory):
        action, _ = model.predict(normaliser.normalize_obs(obs.astype(np.float32)),
                                  deterministic=True)
        return np.asarray(action, np.float64).reshape(len(obs), 1), memory

    out = {}
    for part, cell in eval_cells.items():
        params = eval_sets[part]
        force = baselines.run_episodes(cell, act, params, seed=0)
        target = np.array([float(p.target_force_n) for p in params])
        out[part] = metrics.episode_metrics(force, target, cell.cfg.control_period_s, SETTLE_S,
                                            BAND_N)["mean_abs_err_n"]
    return out


def main(argv=None) -> int:
    parser = common.parser(__doc__, "sb3", "result.json")
    parser.add_argument("--observation", choices=("history", "paper"), default="history")
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--budget-min", type=float, default=40.0,
                        help="stop after this many minutes of training if not in band")
    parser.add_argument("--max-steps", type=int, default=1_000_000,
                        help="the step budget the linear step size falls over")
    parser.add_argument("--eval-every", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    # SB3 and PyTorch are imported only here: the project's own environment lacks them
    import torch
    from grind_mjx.twin.cell import Cell
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    class EvaluateEvery(BaseCallback):
        """Evaluates every `every` steps, records the curve, stops once both parts are in band
        or at the deadline."""

        def __init__(self, every: int, evaluate, deadline: float):
            super().__init__()
            self.every, self.evaluate, self.next_at, self.rows = every, evaluate, every, []
            self.deadline = deadline  # the budget's end (time.time())
            self.scoring_s = 0.0  # time spent scoring, left out of the training time

        def _on_step(self) -> bool:
            if self.num_timesteps < self.next_at:
                return time.time() < self.deadline
            self.next_at += self.every
            started = time.time()
            errors = self.evaluate()
            self.scoring_s += time.time() - started
            row = {"steps": int(self.num_timesteps), "wall_s": round(time.time() - T0, 1),
                   "wall_s_without_scoring": round(time.time() - T0 - self.scoring_s, 1),
                   **{p: round(float(e), 4) for p, e in errors.items()}}
            self.rows.append(row)
            print(f"{row['steps']:>9,} steps {row['wall_s']:>7.0f} s "
                  f"({row['wall_s_without_scoring']:.0f} s without scoring)  " + "  ".join(
                f"{p} {row[p]:.3f} N" for p in PARTS), flush=True)
            return time.time() < self.deadline and not all(row[p] <= BAND_N for p in PARTS)

    TwinTask = twin_task_class()
    torch.set_num_threads(1)  # the environments' processes have the cores
    env = VecNormalize(SubprocVecEnv([lambda i=i: TwinTask(args.observation, args.seed + i)
                                      for i in range(args.envs)]),
                       norm_obs=True, norm_reward=False)
    eval_cells = {p: Cell.build(p, **cell_overrides(args.observation)) for p in PARTS}
    eval_sets = {p: common.evaluation_episodes(c, EVAL_EPISODES)
                 for p, c in eval_cells.items()}
    n_steps = STEPS_PER_BATCH // args.envs  # per environment
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=256, n_epochs=10,
                learning_rate=lambda remaining: 3e-4 * remaining, gamma=0.97, gae_lambda=0.95,
                policy_kwargs={"net_arch": {"pi": HIDDEN, "vf": HIDDEN},
                               "activation_fn": torch.nn.ReLU},
                seed=args.seed, verbose=0)
    callback = EvaluateEvery(args.eval_every, lambda: error_per_part(model, env, eval_cells,
                                                                      eval_sets),
                             time.time() + 60 * args.budget_min)
    model.learn(total_timesteps=args.max_steps, callback=callback)
    env.close()
    met = next((r for r in callback.rows if all(r[p] <= BAND_N for p in PARTS)), None)
    result = {"date": time.strftime("%Y-%m-%d"), "observation": args.observation,
              "envs": args.envs, "passes": 10, "steps_per_batch": n_steps * args.envs,
              "learning_rate": "linear 3e-4 -> 0 over max_steps", "max_steps": args.max_steps,
              "budget_min": args.budget_min, "band_n": BAND_N, "episodes_per_part": EVAL_EPISODES,
              "seconds_to_band": met["wall_s"] if met else None,
              "seconds_to_band_without_scoring": met["wall_s_without_scoring"] if met else None,
              "steps_to_band": met["steps"] if met else None,
              "command_wall_s": round(time.time() - T0, 1), "curve": callback.rows}
    common.save(args.out, result)
    print(f"SB3 PPO ({args.observation}): " + (
        f"within {BAND_N} N on both parts after {met['steps']:,} steps, {met['wall_s']:.0f} s"
        if met else f"not within {BAND_N} N on both parts in {result['command_wall_s']:.0f} s"))
    return 0


def render(results: List[dict]) -> List[str]:
    rows = []
    for r in results:
        d = read(r, "result.json")
        last = d["curve"][-1] if d["curve"] else {}
        met = d["seconds_to_band"] is not None
        rows.append([d["observation"], str(d["envs"]),
                     thousands(d["steps_to_band"]) if met else "-",
                     duration(d["seconds_to_band"]) if met else "not in "
                     + duration(d["command_wall_s"]),
                     duration(d["seconds_to_band_without_scoring"]) if met else "-",
                     " / ".join(n3(last[p]) for p in ("planar", "curved")) if last else "-"])
    return (["Stable-Baselines3's PPO on the twin (`bench/sb3_baseline.py`: 4 subprocess "
             "environments, 10 passes, a linearly falling step size, VecNormalize), scored "
             "every 30,000 steps on evaluate.py's first episode set as evaluate.py scores it. "
             "The time runs from the command to the first evaluation within 0.2 N on both "
             "parts; SB3's own evaluations are serial, and the column without them is the "
             "figure most favourable to SB3.", ""]
            + table(["observation", "environments", "steps to 0.2 N, both parts",
                     "time to 0.2 N", "without its scoring", "last planar / curved, N"], rows)
            + [""] + each(results, lambda r: []))


if __name__ == "__main__":
    sys.exit(main())
