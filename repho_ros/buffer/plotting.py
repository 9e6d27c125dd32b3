"""PNG plot of the adaptive buffer: start distributions, rollout lengths, start slots and tracking targets."""

from __future__ import annotations

import os

import numpy as np


def plot_buffer(buffer, path: str | os.PathLike, fps: float = 30.0) -> str:
    """Three stacked panels over time [s]; returns the written path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(buffer.num_frames) / fps
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for d in buffer.directions:
        axes[0].plot(t, buffer.probabilities(d) * buffer.num_frames, label=d)
        axes[1].plot(t, buffer.rho[d], label=d)
    axes[0].set_ylabel("start prob. x T")
    axes[0].set_title("start distribution (1 = uniform)")
    axes[1].set_ylabel("norm. rollout length")
    axes[1].set_ylim(-0.02, 1.02)
    targets = buffer.targets
    axes[2].fill_between(t, 0, targets.weight, step="mid", alpha=0.4, label="target share of simulated segments")
    axes[2].plot(t, targets.fidelity, label="target fidelity to the input")
    axes[2].plot(
        t, buffer.slots.score[:, 1:].max(1) if buffer.slots.num_slots > 1 else 0 * t, label="best start slot score"
    )
    axes[2].set_ylabel("score / share")
    axes[2].set_ylim(-0.02, 1.02)
    axes[2].set_xlabel("time [s]")
    axes[2].set_title(
        f"kinematic updates ({buffer.cfg.kinematic_updates}): {100 * buffer.coverage():.0f}% of frames, "
        f"{targets.version} segments"
    )
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return str(path)
