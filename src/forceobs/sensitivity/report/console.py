"""The plain-text summary ``forceobs sweep`` prints."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from forceobs.sensitivity.report.html import answer_lines
from forceobs.sensitivity.sweep import AXES


def console_summary(summ: dict[str, Any], out: Path | None = None) -> str:
    """The plain-text summary the CLI prints: ideal case, S per joint and axis, thresholds."""
    lines: list[str] = []
    s = summ["settings"]
    lines.append(f"sensitivity sweep: robot {s['robot']}, trajectories "
                 f"{', '.join(s['trajectories'])}, parameters {', '.join(s['parameters'])}, "
                 f"{len(s['levels'])} levels {min(s['levels']):g}..{max(s['levels']):g}")
    for traj, ic in summ["ideal"].items():
        f = ic["table_4_2_force"]
        w = ic["mape_window_s"]
        lines.append(f"\n[{traj}] ideal case (Table 4.2), force error in N; MAPE in "
                     f"{w[0]:.2f}-{w[1]:.2f} s")
        lines.append("  axis      MAE      RMSE    MAPE %")
        for ax, d in f.items():
            lines.append(f"  {ax:>4} {_num(d['mae']):>8} {_num(d['rmse']):>9} {_num(d['mape']):>9}")
        r = ic["table_4_1_residual"]
        lines.append("  residual MAE per joint (Table 4.1), N m: "
                     + " ".join(f"{_num(d['mae'])}" for d in r.values()))
    sens = summ["sensitivity"]
    for traj in summ["ideal"]:
        for p in s["parameters"]:
            rows = [x for x in sens if x["trajectory"] == traj and x["parameter"] == p
                    and x["metric"] == "mae"]
            if not rows:
                continue
            unit = rows[0]["unit"]
            lines.append(f"\n[{traj}] sensitivity S_mae to {p} ({unit}; R² of the fit)")
            lines.append("  target          S_x             S_y             S_z")
            for tgt in dict.fromkeys(x["target"] for x in rows):
                cells = []
                for ax in AXES:
                    x = next(r for r in rows if r["target"] == tgt and r["axis"] == ax)
                    cells.append(f"{_num(x['S']):>8} ({_num(x['r2'], 3):>5})")
                lines.append(f"  {tgt:<10} " + " ".join(cells))
    th = summ["thresholds"]
    if th:
        lines.append(f"\nall-joint uncertainty at which MAPE reaches {s['mape_limit']:g} % "
                     "(thesis, Coulomb: x 1 %, y 1 %, z 5 % / 3 %)")
        for traj in summ["ideal"]:
            for p in s["parameters"]:
                rows = [x for x in th if x["trajectory"] == traj and x["parameter"] == p]
                if rows:
                    levels = ", ".join(
                        f"{r['axis']} {_num(r['level'], 3)}" if r["level"] is not None else
                        f"{r['axis']} > range" if r.get("mape_defined", True) else
                        f"{r['axis']} n/a (no force)" for r in rows)
                    lines.append(f"  [{traj}] {p} ({rows[0]['unit']}): {levels}")
    rc = summ["residual_check"]
    if rc:
        worst = max(abs(r["residual_error"] - r["injected"]) for r in rc
                    if r["residual_error"] is not None)
        lines.append(f"\nresidual error while moving = injected Coulomb error "
                     f"{rc[0]['injected']:.3g} N m (level {rc[0]['level_pct']:+g} %) within "
                     f"{worst:.2g} N m on every joint")
    answer = answer_lines(summ)
    if answer:
        lines.append("\nanswer:")
        lines += [f"  {line}" for line in answer]
    for n in summ.get("notes", []):
        lines.append(f"note: {n}")
    t = summ.get("timings", {})
    if t:
        lines.append("time: " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in t.items()))
    if out is not None:
        lines.append(f"report: {Path(out) / 'index.html'}")
    return "\n".join(lines)


def _num(v: Any, digits: int = 4) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}g}"
