"""The event table ``forceobs localize`` prints: one line per contact event, and, when the log
carries simulated pushes, each event against its push."""

from __future__ import annotations

from typing import Any

import numpy as np


def event_spans(detected: np.ndarray) -> list[tuple[int, int]]:
    """Runs ``[a, b)`` of consecutive detected samples."""
    d = np.concatenate([[False], np.asarray(detected, bool), [False]])
    edges = np.flatnonzero(np.diff(d.astype(int)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def event_rows(res: Any) -> list[dict[str, Any]]:
    """Per event: time span (s), link, point in the link frame at the event's middle (m), median
    force magnitude (N), the stated point (m) and force (N) uncertainties, the link's confidence
    (its share of the consistent points' evidence; None: a link without geometry may hold it)
    and the ambiguous flag."""
    names = res.link_names()
    settled = {round(float(ev["start"]), 9): ev
               for ev in (getattr(res, "settings", None) or {}).get("events", [])}
    rows = []
    for a, b in event_spans(res.detected):
        k = (a + b - 1) // 2
        ev = settled.get(round(float(res.t[a]), 9), {})
        conf = ev.get("link_confidence")
        rows.append({"a": a, "b": b, "start": float(res.t[a]), "end": float(res.t[b - 1]),
                     "link": names[k], "point_link": np.asarray(res.point_link[k], float),
                     "force": float(np.median(np.linalg.norm(res.force[a:b], axis=1))),
                     "uncertainty": float(res.uncertainty[k]),
                     "force_uncertainty": ev.get("force_uncertainty"),
                     "confidence": None if conf is None else conf.get(names[k]),
                     "ambiguous": bool(np.any(res.ambiguous[a:b]))})
    return rows


def _mm(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{1e3 * x:.0f}" for x in p) + ")" if np.all(np.isfinite(p)) else "-"


def event_table(res: Any, truth: Any = None, bodies: dict[str, tuple[str, ...]] | None = None
                ) -> list[str]:
    """The lines to print: the events, and each against the push it overlaps most (``truth``:
    :class:`~forceobs.sim.pushes.PushTruth` of the log, or ``None``)."""
    rows = event_rows(res)
    lines = [f"{len(rows)} contact event(s)" + (":" if rows else "")]
    if rows:
        lines.append(f"  {'start - end s':<19}{'link':<22}{'conf':>5}  "
                     f"{'point in link frame mm':<24}{'+- mm':>7}{'|f| N':>8}{'+- N':>7}"
                     "  ambiguous")
    for r in rows:
        unc = f"{1e3 * r['uncertainty']:.0f}" if np.isfinite(r["uncertainty"]) else "-"
        fu = "-" if r.get("force_uncertainty") is None else f"{r['force_uncertainty']:.1f}"
        conf = "-" if r.get("confidence") is None else f"{r['confidence']:.2f}"
        lines.append(f"  {r['start']:8.3f} - {r['end']:<8.3f}{r['link']:<22}{conf:>5}  "
                     f"{_mm(r['point_link']):<24}{unc:>7}{r['force']:8.1f}{fu:>7}  "
                     f"{'yes' if r['ambiguous'] else 'no'}")
    if truth is None:
        return lines
    found, point_err, force_err = 0, [], []
    lines.append(f"against the log's {len(truth.pushes)} simulated push(es):")
    for i, push in enumerate(truth.pushes):
        active = truth.active[:, i]
        best = max(rows, key=lambda r: int(active[r["a"]:r["b"]].sum()), default=None)
        if best is None or not active[best["a"]:best["b"]].any():
            lines.append(f"  push {i + 1} on {push.link}: not found")
            continue
        ks = np.flatnonzero(active[best["a"]:best["b"]]) + best["a"]
        same = bodies.get(best["link"], (best["link"],)) if bodies else (best["link"],)
        right = push.link in same
        found += right
        k = ks[len(ks) // 2]
        perr = float(np.linalg.norm(res.point_world[k] - truth.point[k, i]))
        fnorm = np.linalg.norm(truth.force[ks, i], axis=1)
        ferr = float(np.median(np.abs(np.linalg.norm(res.force[ks], axis=1) - fnorm)
                               / np.maximum(fnorm, 1e-9)))
        if right:
            point_err.append(perr)
            force_err.append(ferr)
        within = "within" if perr <= best["uncertainty"] else "outside"
        lines.append(f"  push {i + 1} on {push.link}: event at {best['start']:.3f} s on "
                     f"{best['link']} ({'right' if right else 'wrong'} body), point "
                     f"{1e3 * perr:.1f} mm off ({within} its +-), force {100 * ferr:.1f} % off")
    if point_err:
        lines.append(f"  {found} of {len(truth.pushes)} on the right body; point error median "
                     f"{1e3 * np.median(point_err):.1f} mm, force error median "
                     f"{100 * np.median(force_err):.1f} %")
    return lines
