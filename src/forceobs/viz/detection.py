"""Figure of a detection: each joint's residual inside its time-varying bound, alarms shaded."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from forceobs.io.files import atomic_path
from forceobs.observers.contact.detect import Detection, Thresholds
from forceobs.observers.noise import runs
from forceobs.plotting import pyplot


def plot_detection(path: str | Path, residual: np.ndarray, thresholds: Thresholds,
                   detection: Detection, *, joint_names: Sequence[str] | None = None,
                   contact: np.ndarray | None = None, title: str = "",
                   windows: Sequence[tuple[float, float]] = ()) -> Path:
    """Write a PNG (atomically): per joint the residual (N m), its +-bounds (model, total), alarms.

    ``contact``: true flag (N,), a grey band; ``windows``: extra ``(start, end)`` spans in s.
    """
    plt = pyplot()
    r = np.asarray(residual, float)
    t = thresholds.t
    nv = r.shape[1]
    names = list(joint_names) if joint_names is not None else [f"joint {j + 1}" for j in range(nv)]
    fig, axes = plt.subplots(nv, 1, figsize=(10, 1.6 * nv + 0.8), sharex=True, squeeze=False)
    spans = [(t[a], t[b - 1]) for a, b in zip(detection.onset, detection.end, strict=True)]
    truth = []
    if contact is not None:
        s, e = runs(np.asarray(contact, bool))
        truth = [(t[a], t[b - 1]) for a, b in zip(s, e, strict=True)]
    for j, ax in enumerate(axes[:, 0]):
        for a, b in list(truth) + list(windows):
            ax.axvspan(a, b, color="0.85", lw=0)
        for a, b in spans:
            ax.axvspan(a, b, color="tab:red", alpha=0.18, lw=0)
        ax.fill_between(t, -thresholds.bound[:, j], thresholds.bound[:, j], color="tab:green",
                        alpha=0.25, lw=0, label="bound (model + noise)")
        ax.plot(t, thresholds.model[:, j], color="tab:green", lw=0.6, ls="--",
                label="model-error part")
        ax.plot(t, -thresholds.model[:, j], color="tab:green", lw=0.6, ls="--")
        ax.plot(t, r[:, j], color="tab:blue", lw=0.8, label="residual")
        ax.set_ylabel(f"{names[j]}\nN m", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("t (s)")
    extra = ("; grey: true contact" if truth else "") + ("; grey: pushes" if windows else "")
    fig.suptitle((title + "\n" if title else "") + f"red: {len(spans)} alarm event(s){extra}",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path
