"""Figures of a run and of an evaluation (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import csv
from typing import Dict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

WRENCH_LABELS = ("Fx [N]", "Fy [N]", "Fz [N]", "Tx [N m]", "Ty [N m]", "Tz [N m]")


def reward_curve(progress_csv: str, out_png: str) -> None:
    """Evaluation episode reward against environment steps (the paper's Figs. 10 and 13)."""
    with open(progress_csv) as f:
        rows = list(csv.DictReader(f))
    steps = np.array([float(r["step"]) for r in rows])
    reward = np.array([float(r["eval_episode_reward"]) for r in rows])
    err = np.array([float(r["eval_mean_abs_force_error_n"]) for r in rows])
    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=100)
    ax.plot(steps, reward, "o-", color="tab:blue")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("total reward per episode", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(steps, err, "s--", color="tab:red", ms=3)
    ax2.set_ylabel("mean |F - F_target| [N]", color="tab:red")
    ax2.set_yscale("log")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)


def force_traces(wrenches: Dict[str, Dict[str, np.ndarray]], control_period_s: float,
                 out_png: str, target_force_n: float | None = None) -> None:
    """Six wrench components over one episode per workpiece and controller (Figs. 9, 11).

    Args:
      wrenches: {workpiece: {controller: (T, 6) compensated wrench}}.
    """
    names = list(wrenches)
    fig, axes = plt.subplots(6, len(names), figsize=(5 * len(names), 9), dpi=90, sharex=True,
                             squeeze=False)
    for col, wp in enumerate(names):
        for ctrl, w in wrenches[wp].items():
            t = np.arange(1, len(w) + 1) * control_period_s
            for row in range(6):
                axes[row, col].plot(t, w[:, row], label=ctrl, lw=1)
        for row in range(6):
            axes[row, col].set_ylabel(WRENCH_LABELS[row])
            axes[row, col].grid(alpha=0.3)
        if target_force_n is not None:
            axes[2, col].axhline(target_force_n, color="k", lw=0.6, ls=":")
        axes[0, col].set_title(f"{wp} workpiece")
        axes[0, col].legend(fontsize=8)
        axes[-1, col].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)


def normal_force_traces(wrenches: Dict[str, Dict[str, np.ndarray]], control_period_s: float,
                        out_png: str, target_force_n: float,
                        controllers=("none", "pi", "ppo")) -> None:
    """The sensor's Fz over one episode per workpiece: PPO against the PI and no control, one
    panel per workpiece (the README's figure).

    Args:
      wrenches: {workpiece: {controller: (T, 6) compensated wrench}}; `controllers` are drawn
        where present.
    """
    names = list(wrenches)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 2.8), dpi=100,
                             sharey=True, squeeze=False)
    labels = {"none": "no control", "pi": "tuned PI", "ppo": "PPO"}
    for ax, wp in zip(axes[0], names):
        for ctrl in controllers:
            if ctrl in wrenches[wp]:
                w = wrenches[wp][ctrl]
                ax.plot(np.arange(1, len(w) + 1) * control_period_s, w[:, 2],
                        label=labels.get(ctrl, ctrl), lw=1.2)
        ax.axhline(target_force_n, color="k", lw=0.6, ls=":")
        ax.set_title(f"{wp} workpiece")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("Fz [N]")
    axes[0, -1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)


def sweep_plot(families: Dict[str, tuple], out_png: str, engine: str = "") -> None:
    """Mean |F - F_target| against workpiece stiffness: one panel per part family, one line per
    controller. `families`: name -> (stiffness (K,) N/m, {controller: errors (K,) N})."""
    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families), 3.6), dpi=100,
                             sharey=True, squeeze=False)
    for ax, (family, (stiffness, errors)) in zip(axes[0], families.items()):
        for ctrl, err in errors.items():
            ax.plot(stiffness, err, "o-", label=ctrl, ms=3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("workpiece stiffness [N/m]")
        ax.axhline(0.2, color="k", lw=0.6, ls=":")
        ax.grid(alpha=0.3, which="both")
        ax.set_title(f"{family} ({engine})" if engine else family)
    axes[0, 0].set_ylabel("mean |F - F_target| after settling [N]")
    axes[0, -1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)


def removal_plot(profiles: Dict[str, tuple], depth_map: tuple, target_depth_um: float,
                 out_png: str, title: str = "", xlabel: str = "arc along the path [mm]",
                 ylabel: str = "centre-line depth [um]") -> None:
    """The depth a pass left: the centre-line profile, one curve per controller, and one
    controller's depth map.

    Args:
      profiles: {controller: (position (N,) m, depth (N,) m)}: along the path's centre line,
        or as `xlabel` says.
      depth_map: (name, depth (Gy, Gx) m, origin (2,) m, cell size m).
    """
    fig, (ax, ax_map) = plt.subplots(2, 1, figsize=(7, 6), dpi=100)
    for ctrl, (arc, depth) in profiles.items():
        ax.plot(arc * 1e3, depth * 1e6, label=ctrl, lw=1)
    ax.axhline(target_depth_um, color="k", lw=0.6, ls=":")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or "depth after one pass")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name, grid, origin, cell = depth_map
    gy, gx = grid.shape
    extent = [origin[0] * 1e3, (origin[0] + gx * cell) * 1e3, origin[1] * 1e3,
              (origin[1] + gy * cell) * 1e3]
    image = ax_map.imshow(grid * 1e6, origin="lower", extent=extent, cmap="magma",
                          aspect="equal")
    fig.colorbar(image, ax=ax_map, label="depth [um]")
    ax_map.set_xlabel("x [mm]")
    ax_map.set_ylabel("y [mm]")
    ax_map.set_title(f"depth map ({name})")
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)
