"""A figure and a small HTML page of one ``forceobs observe`` run: the residual per joint, the
force with its band, the standstill spans and the log's true contact (when it has one)."""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

#: At most this many points a line (every n-th sample beyond it; the report is a look, the
#: numbers are in the output file).
MAX_POINTS = 20_000


def _spans(flag: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    d = np.concatenate([[False], np.asarray(flag, bool), [False]]).astype(int)
    edges = np.flatnonzero(np.diff(d))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def estimate_figure(t: np.ndarray, residual: np.ndarray, force: np.ndarray, *,
                    band: np.ndarray | None = None, standstill: np.ndarray | None = None,
                    contact: np.ndarray | None = None, true_force: np.ndarray | None = None,
                    dof_names: Sequence[str] = (), frame: str = "", title: str = "") -> bytes:
    """The run as a PNG (bytes): one panel per joint's residual (N m), one for the force
    components and one for its magnitude with the band ``|f| +- |band|`` (N).

    Args:
        t: (N,) s. residual: (N, nv) N m. force: (N, 3) N (the first three columns are used).
        band: (N, 3) half-width of the force per axis, N (``observe --deadband``), or None.
        standstill: (N,) samples with a joint inside the deadband (shaded grey).
        contact: (N,) the log's true contact flag (shaded red), or None.
        true_force: (N, 3) the log's true force at the same frame, or None.
    """
    from forceobs.plotting import pyplot

    plt = pyplot()
    step = max(1, int(np.ceil(len(t) / MAX_POINTS)))
    sl = slice(None, None, step)
    tt = np.asarray(t)[sl]
    r = np.asarray(residual)[sl]
    f = np.asarray(force)[sl, :3]
    nv = r.shape[1]
    names = list(dof_names) or [f"joint {j + 1}" for j in range(nv)]
    fig, axes = plt.subplots(nv + 2, 1, figsize=(10, 1.25 * nv + 4.2), sharex=True)
    shade = []
    if standstill is not None and np.any(standstill):
        shade += [(a, b, "0.88", "standstill (a joint in the deadband)")
                  for a, b in _spans(standstill, t)]
    if contact is not None and np.any(contact):
        shade += [(a, b, "#f4c7c3", "true contact") for a, b in _spans(contact, t)]
    labelled: set[str] = set()
    for ax in axes:
        for a, b, color, label in shade:
            ax.axvspan(a, b, color=color, lw=0, zorder=0,
                       label=label if label not in labelled and ax is axes[-1] else None)
            if ax is axes[-1]:
                labelled.add(label)
        ax.grid(alpha=0.3)
    for j in range(nv):
        axes[j].plot(tt, r[:, j], lw=0.8, color="tab:blue")
        axes[j].set_ylabel(f"{names[j]}\n[N m]", fontsize=8)
    colors = ("tab:red", "tab:green", "tab:blue")
    for k, axis in enumerate("xyz"):
        axes[nv].plot(tt, f[:, k], lw=0.9, color=colors[k], label=f"$f_{axis}$")
        if true_force is not None:
            axes[nv].plot(tt, np.asarray(true_force)[sl, k], lw=1.6, color=colors[k], alpha=0.35)
    axes[nv].set_ylabel("force\n[N]", fontsize=8)
    axes[nv].legend(loc="upper right", fontsize=7, ncol=3)
    mag = np.linalg.norm(f, axis=1)
    ax = axes[nv + 1]
    if band is not None:
        half = np.linalg.norm(np.asarray(band)[sl, :3], axis=1)
        ax.fill_between(tt, np.maximum(mag - half, 0.0), mag + half, color="tab:purple",
                        alpha=0.25, lw=0, label="band (friction at standstill)")
    ax.plot(tt, mag, lw=0.9, color="tab:purple", label="|f| estimated")
    if true_force is not None:
        ax.plot(tt, np.linalg.norm(np.asarray(true_force)[sl, :3], axis=1), lw=1.6,
                color="black", alpha=0.4, label="|f| true")
    ax.set_ylabel("|f|\n[N]", fontsize=8)
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=7)
    axes[0].set_title(title or f"residual per joint and force at {frame}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def report_page(png: bytes, rows: Sequence[tuple[str, str]], title: str) -> str:
    """A self-contained HTML page: a table of ``(what, value)`` rows and the figure inline."""
    data = base64.b64encode(png).decode("ascii")
    table = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                    for k, v in rows)
    style = ("body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;font-size:13px;margin:1em 0}"
             "td,th{border:1px solid #ccc;padding:3px 10px;text-align:left}"
             "th{background:#f2f2f2;font-weight:normal}img{max-width:100%}")
    return ("<!doctype html><html><head><meta charset='utf-8'>"
            f"<title>{html.escape(title)}</title><style>{style}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><table>{table}</table>"
            f"<img alt='residual per joint and force' src='data:image/png;base64,{data}'>"
            "</body></html>\n")


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all."""
    from forceobs.io.files import atomic_path

    with atomic_path(Path(path)) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
