"""The sweep report's index.html: the answer and its figure, the figures, tables, settings."""

from __future__ import annotations

import html
import math
from typing import Any

from forceobs.sensitivity.sweep import AXES


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return html.escape(str(v))


def _table(header: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


#: What each figure shows, by the part of its file name after ``fig_4_NN_``.
CAPTIONS = {
    "estimate": "Estimated and true contact force along the run with the exact model (the "
                "ideal case; thesis Fig. 4.10).",
    "residual": "Residual error r - tau_ext per joint with the {p} error on all joints at the "
                "largest level: the error the observer inherits (thesis Fig. 4.12).",
    "all": "The force estimate with the {p} error on all joints at each level (thesis Fig. "
           "4.15).",
    "one": "The force estimate with the {p} error on one joint only (thesis Fig. 4.17).",
    "error": "Force error against the {p} uncertainty on one joint: how it grows (thesis Fig. "
             "4.19).",
    "sensitivity": "Sensitivity S per joint and force axis: the force error per unit of {p} "
                   "uncertainty on that joint; the tallest bar is the joint to know best "
                   "(thesis Fig. 4.21).",
    "mape": "Force error (MAPE in the contact window) against the {p} uncertainty on all "
            "joints; the dashed line is the limit the answer above is read at (thesis Fig. "
            "4.23).",
}

#: Units of the settings shown in the report (others are plain values).
SETTING_UNITS = {"gain": "1/s", "dt": "s", "control_dt": "s", "force": "N",
                 "window_margin": "s", "mape_limit": "%", "payload_mass": "kg"}


def caption(image: str) -> str:
    """The words under a figure of the report (its file name when it is not one we know)."""
    stem = image.rsplit(".", 1)[0]
    parts = stem.split("_")
    kind, param = parts[-1], "_".join(parts[3:-1]) or "model"
    text = CAPTIONS.get(kind)
    return text.format(p=param) if text else stem


def _setting(key: str, value: Any) -> str:
    if isinstance(value, list):
        text = ", ".join(str(v) for v in value)
    elif isinstance(value, dict):
        text = ", ".join(f"{k} = {v}" for k, v in value.items())
    elif value is None:
        text = "none"
    else:
        text = f"{value:g}" if isinstance(value, float) else str(value)
    unit = SETTING_UNITS.get(key)
    return f"{text} {unit}" if unit and value is not None else text


def answer_lines(summ: dict[str, Any]) -> list[str]:
    """The report's answer in words: per trajectory and parameter, the uncertainty on all
    joints at which the force error reaches the MAPE limit, and the joint that matters most."""
    limit = summ["settings"]["mape_limit"]
    out = []
    keyed: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in summ["thresholds"]:
        keyed.setdefault((r["trajectory"], r["parameter"]), []).append(r)
    for (traj, param), rows in keyed.items():
        rows = [r for r in rows if r.get("mape_defined", True)]  # an axis with no force: none
        if not rows:
            continue
        reached = [r for r in rows if r["level"] is not None and math.isfinite(r["level"])]
        if reached:
            worst = min(reached, key=lambda r: r["level"])
            others = ", ".join(f"{r['level']:.3g} {r['unit']} for {r['axis']}"
                               for r in reached if r is not worst)
            text = (f"{traj}: know {param} within {worst['level']:.3g} {worst['unit']} on all "
                    f"joints to keep the force error under {limit:g} % on {worst['axis']}"
                    + (f" ({others})" if others else ""))
            missing = [r["axis"] for r in rows if r not in reached]
            if missing:
                verb = "stays" if len(missing) == 1 else "stay"
                text += f"; {', '.join(missing)} {verb} under it over the whole swept range"
        else:
            text = (f"{traj}: the force error stays under {limit:g} % on every axis over the "
                    f"whole swept {param} range")
        sens = [r for r in summ["sensitivity"] if r["trajectory"] == traj
                and r["parameter"] == param and r["metric"] == "mae"
                and r["target"] != "all" and r["S"] is not None and math.isfinite(r["S"])]
        if sens:
            top = max(sens, key=lambda r: abs(r["S"]))
            text += (f". The joint that matters most: {top['target']} "
                     f"({abs(top['S']):.3g} {top['unit']} on {top['axis']})")
        out.append(text + ".")
    return out


def index_html(summ: dict[str, Any], images: list[str], extra: list[str]) -> str:
    """The report page: the answer and its figure first, then the figures with captions, the
    tables, and the settings."""
    s = summ["settings"]
    parts = []
    parts.append(f"<h1>Sensitivity sweep: {html.escape(str(s['robot']))}</h1>")
    parts.append("<p>How wrong the momentum observer's contact-force estimate gets when its model "
                 "is wrong (thesis 001, ch. 4). The simulated robot never changes; only the "
                 "observer's model does.</p>")
    parts.append("<h2>Answer</h2><ul>" + "".join(f"<li>{html.escape(line)}</li>"
                                                for line in answer_lines(summ)) + "</ul>")
    lead = [im for im in images if im.endswith("_mape.png")][:1]
    for im in lead:
        parts.append(f"<figure><img src='{html.escape(im)}' alt='{html.escape(caption(im))}'>"
                     f"<figcaption>{html.escape(caption(im))}</figcaption></figure>")
    parts.append("<h2>Figures</h2>" + "".join(
        f"<figure><img src='{html.escape(im)}' alt='{html.escape(caption(im))}'>"
        f"<figcaption>{html.escape(caption(im))}</figcaption></figure>"
        for im in images if im not in lead))
    for traj, ic in summ["ideal"].items():
        t41 = [[j, d["mae"], d["rmse"]] for j, d in ic["table_4_1_residual"].items()]
        t42 = [[a, d["mae"], d["rmse"], d["mape"]] for a, d in ic["table_4_2_force"].items()]
        w = ic["mape_window_s"]
        parts.append(f"<h2>Ideal case, {html.escape(traj)}</h2><div class='row'>"
                     "<div><h3>Table 4.1: residual r - τ<sub>ext</sub> [N m]</h3>"
                     + _table(["joint", "MAE", "RMSE"], t41) + "</div><div>"
                     f"<h3>Table 4.2: force [N], MAPE [%] in {w[0]:.3f}-{w[1]:.3f} s</h3>"
                     + _table(["axis", "MAE", "RMSE", "MAPE"], t42) + "</div></div>")
    th = [[r["trajectory"], r["parameter"], r["axis"], r["level"], r["level_neg"], r["level_pos"],
           r["unit"]] for r in summ["thresholds"]]
    parts.append(f"<h2>Uncertainty on all joints at which MAPE reaches {s['mape_limit']:g} %</h2>"
                 "<p>Thesis (Coulomb): about 1 % for x and y, 5 % (trajectory 1) and 3 % "
                 "(trajectory 2) for z. – : not reached in the swept range.</p>"
                 + _table(["trajectory", "parameter", "axis", "level", "negative side",
                           "positive side", "unit"], th))
    rc = summ["residual_check"]
    if rc:
        parts.append("<h2>Residual error = injected Coulomb error</h2>"
                     "<p>Median |r - τ<sub>ext</sub>| while the joint moves, all joints at the "
                     "largest level (thesis: 0.3 N m for 10 % of 3 N m).</p>"
                     + _table(["trajectory", "joint", "level %", "injected N m",
                               "residual error N m"],
                              [[r["trajectory"], r["joint"], r["level_pct"], r["injected"],
                                r["residual_error"]] for r in rc]))
    sens = [[r["trajectory"], r["parameter"], r["target"], r["axis"], r["metric"], r["S"],
             r["r2"], r["S_neg"], r["S_pos"], r["unit"]] for r in summ["sensitivity"]]
    pivots = []
    for traj in summ["ideal"]:
        for p in s["parameters"]:
            rows = [r for r in summ["sensitivity"] if r["trajectory"] == traj
                    and r["parameter"] == p and r["metric"] == "mae"]
            if not rows:
                continue
            table = []
            for tgt in dict.fromkeys(r["target"] for r in rows):
                cells: list[Any] = [tgt]
                for ax in AXES:
                    x = next(r for r in rows if r["target"] == tgt and r["axis"] == ax)
                    cells += [x["S"], x["r2"]]
                table.append(cells)
            pivots.append(f"<div><h3>{html.escape(traj)}: S<sub>mae</sub> to {html.escape(p)} "
                          f"[{html.escape(rows[0]['unit'])}]</h3>"
                          + _table(["target", "S x", "R² x", "S y", "R² y", "S z", "R² z"],
                                   table) + "</div>")
    parts.append("<h2>Sensitivity S (slope of the error against |uncertainty|)</h2>"
                 "<p>Thesis: S up to about 0.3 N/% (x, y, joint 3, trajectory 1) and 0.5 N/% "
                 "(z, joint 4, trajectory 2).</p><div class='row'>" + "".join(pivots)
                 + "</div><details><summary>all fits (MAE and RMSE, one-sided slopes)</summary>"
                 + _table(["trajectory", "parameter", "target", "axis", "metric", "S", "R²",
                           "S (neg)", "S (pos)", "unit"], sens) + "</details>")
    parts += extra
    parts.append("<h2>Settings</h2>" + _table(["setting", "value"],
                                              [[k, _setting(k, v)] for k, v in s.items()]))
    if summ.get("notes"):
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>"
                                                    for n in summ["notes"]) + "</ul>")
    t = summ.get("timings", {})
    parts.append("<p class='small'>Files: metrics.csv, summary.json. Wall time: "
                 + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()) + ".</p>")
    style = ("body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;font-size:13px;margin:.5em 0}"
             "td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}"
             "th{background:#f2f2f2}.row{display:flex;gap:2em;flex-wrap:wrap}"
             "img{max-width:100%;border:1px solid #eee}.small{color:#777;font-size:12px}")
    return ("<!doctype html><html><head><meta charset='utf-8'><title>forceobs sweep</title>"
            f"<style>{style}</style></head><body>" + "\n".join(parts) + "</body></html>\n")
