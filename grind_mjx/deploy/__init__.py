"""Deploying a policy on a robot: the control loop, its robots and its logs (docs/real-cell.md)."""
