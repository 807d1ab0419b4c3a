"""Training with brax's PPO: run config and presets (no JAX), the policy and its export, the
evaluator, run directory, progress, checkpoints, processes, the replication check; `run.py`
orchestrates a run."""
