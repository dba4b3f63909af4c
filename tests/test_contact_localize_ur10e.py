"""`forceobs localize` on the real UR10e hand pushes (Mamedov & Mikhel 2020, ../shared/data/ur10e).

The log has no force ground truth; what is known is when the person pushed (the windows counted
by hand on the residual and joint-velocity plots, docs/detection.md) and that the pushes stand
out by tens of newtons (the data's README). The localizer runs from the raw CSV with the CLI's
options only, its default uncertainty-aware detection (the default model-error bands)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from forceobs.cli import main

#: Hand-counted push windows in ur-20_01_22-push_pose_1.csv, s (controller clock).
#: Hand-counted push windows on the controller's clock (the log starts at T0 = 200.533 s);
#: forceobs counts time from the log's first sample.
T0 = 200.533
PUSHES = [(a - T0, b - T0) for a, b in
          [(202.4, 204.0), (205.0, 206.7), (208.5, 210.4), (212.3, 214.3)]]
REPO = Path(__file__).resolve().parents[1]


def test_each_hand_push_is_one_localized_event(ur10e_data, tmp_path):
    out = tmp_path / "loc.npz"
    assert main(["localize", str(ur10e_data / "ur-20_01_22-push_pose_1.csv"),
                 "--columns", str(REPO / "robots/ur10e/ur10e_csv.toml"), "--robot", "ur10e",
                 "--friction", str(REPO / "robots/ur10e/ur10e_friction_smooth.json"),
                 "--gain", "10", "--out", str(out)]) == 0
    with np.load(out) as z:
        t, det = z["t"], z["detected"].astype(bool)
        force = z["force"]
        settings = json.loads(str(z["settings"]))
    events = settings["events"]
    assert len(events) == 4
    for e, (lo, hi) in zip(events, PUSHES, strict=True):
        assert lo <= e["start"] < e["end"] <= hi
    # nothing outside the pushes, and pushes of tens of newtons while detected
    inside = np.zeros(len(t), bool)
    for lo, hi in PUSHES:
        inside |= (t >= lo) & (t <= hi)
    assert not (det & ~inside).any()
    f = np.linalg.norm(force[det], axis=1)
    assert 20.0 < float(np.median(f)) < 150.0
    assert np.isfinite(force[det]).all()
