"""`forceobs detect` and `forceobs localize` on the real UR10e pushes (../shared/data/ur10e):
one detector behind both (the same gain default, `--gain auto`, `--free`, `--n-sigma`), and
what the localizer says when the arm's links have no collision geometry."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forceobs.cli import main

#: Hand-counted push windows in ur-20_01_22-push_pose_1.csv, s (controller clock).
#: Hand-counted push windows on the controller's clock (the log starts at T0 = 200.533 s);
#: forceobs counts time from the log's first sample.
T0 = 200.533
PUSHES = [(a - T0, b - T0) for a, b in
          [(202.4, 204.0), (205.0, 206.7), (208.5, 210.4), (212.3, 214.3)]]
COLUMNS = ["--columns", "robots/ur10e/ur10e_csv.toml", "--robot", "ur10e",
           "--friction", "robots/ur10e/ur10e_friction_smooth.json"]


def _events(path, key: str) -> list[tuple[float, float]]:
    with np.load(path) as z:
        t, flag = z["t"], z[key].astype(bool)
    d = np.diff(np.concatenate([[0], flag.astype(int), [0]]))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(np.flatnonzero(d == 1),
                                                           np.flatnonzero(d == -1),
                                                           strict=True)]


def _settings(path) -> dict:
    with np.load(path) as z:
        return json.loads(str(z["settings"]))


@pytest.fixture(scope="module")
def runs(ur10e_data, tmp_path_factory):
    log = str(ur10e_data / "ur-20_01_22-push_pose_1.csv")
    out = tmp_path_factory.mktemp("one")
    paths = {"detect": out / "det.npz", "localize": out / "loc.npz",
             "meshes": out / "mesh.npz"}
    assert main(["detect", log, *COLUMNS, "--out", str(paths["detect"])]) == 0
    assert main(["localize", log, *COLUMNS, "--out", str(paths["localize"])]) == 0
    assert main(["localize", log, *COLUMNS, "--package-dir", str(ur10e_data),
                 "--out", str(paths["meshes"])]) == 0
    return paths


@pytest.mark.slow
def test_detect_and_localize_find_the_same_events(runs) -> None:
    det = _events(runs["detect"], "detected")
    loc = _events(runs["localize"], "detected")
    assert det == loc
    assert len(det) == len(PUSHES)
    for (a, b), (s, _end) in zip(PUSHES, det, strict=True):
        assert a <= s < b
    assert _settings(runs["detect"])["gain"] == [1000.0] * 6
    assert _settings(runs["localize"])["gain"] == 1000.0


@pytest.mark.slow
def test_no_link_is_determined_because_it_is_the_only_candidate(runs) -> None:
    """The shipped UR10e has no meshes: only ee_link's 1 cm box is a candidate surface. Every
    push loads the shoulder or elbow joints (their links are consistent), so every event is
    ambiguous, its uncertainty reaching those links (tens of cm), and the links are named."""
    s = _settings(runs["localize"])
    assert s["links"] == ["ee_link"]
    assert s["links_without_geometry"] == ["shoulder_link", "upper_arm_link", "forearm_link",
                                           "wrist_1_link", "wrist_2_link"]
    assert len(s["events"]) == 4
    for ev in s["events"]:
        assert ev["ambiguous"] and ev["uncovered_candidates"]
        assert ev["uncertainty"] > 0.3
        assert ev["link_confidence"] is None        # shares among the candidates only
        assert ev["force_uncertainty"] is None
    with np.load(runs["localize"]) as z:
        assert z["ambiguous"][z["detected"]].all()
    # with the arm's collision meshes every link is a candidate and none is left out
    m = _settings(runs["meshes"])
    assert m["links_without_geometry"] == []
    assert len(m["links"]) == 6
    assert all(not ev["uncovered_candidates"] for ev in m["events"])
    # the link has a confidence (its share of the consistent set), which sums to one
    for ev in m["events"]:
        conf = ev["link_confidence"]
        assert sum(conf.values()) == pytest.approx(1.0, abs=0.01)
        assert conf[ev["link"]] == max(conf.values())
        # and the force an uncertainty in N, below the pushes' tens of newtons
        assert 0.0 < ev["force_uncertainty"] < 50.0


@pytest.mark.slow
def test_gain_auto_free_and_n_sigma(ur10e_data, tmp_path, capsys) -> None:
    log = str(ur10e_data / "ur-20_01_22-push_pose_1.csv")
    det, loc = tmp_path / "det.npz", tmp_path / "loc.npz"
    auto = ["--gain", "auto", "--free", "14:18"]
    assert main(["detect", log, *COLUMNS, *auto, "--out", str(det)]) == 0
    assert main(["localize", log, *COLUMNS, *auto, "--out", str(loc)]) == 0
    assert "gain auto on 14.01..18 s" in capsys.readouterr().err
    assert _events(det, "detected") == _events(loc, "detected")
    assert len(_events(det, "detected")) == len(PUSHES)
    for path in (det, loc):
        s = _settings(path)
        assert s["gain_auto"]["span"][0] == pytest.approx(14.0, abs=0.02)
        assert np.allclose(s["gain"], 2 * np.pi * 10.0)
    # --n-sigma reaches localize's detection: a wider noise margin flags fewer samples
    wide = tmp_path / "wide.npz"
    assert main(["localize", log, *COLUMNS, "--n-sigma", "40", "--out", str(wide)]) == 0
    with np.load(wide) as z, np.load(loc) as z0:
        assert 0 < z["detected"].sum() < z0["detected"].sum()
    assert _settings(wide)["n_sigma"] == 40.0


def test_bad_free_and_n_sigma_are_named(ur10e_data, tmp_path, capsys) -> None:
    log = str(ur10e_data / "ur-20_01_22-push_pose_1.csv")
    out = tmp_path / "x.npz"
    assert main(["localize", log, *COLUMNS, "--n-sigma", "-1", "--out", str(out)]) == 2
    assert "--n-sigma" in capsys.readouterr().err
    assert main(["detect", log, *COLUMNS, "--free", "5:2", "--out", str(out)]) == 2
    assert "--free" in capsys.readouterr().err
    assert main(["localize", log, *COLUMNS, "--bandwidth", "5", "--out", str(out)]) == 2
    assert "--bandwidth" in capsys.readouterr().err
    # forward Euler diverges at K h = 10 (1000 1/s at 100 Hz): refused as by observe
    assert main(["detect", log, *COLUMNS, "--method", "euler", "--out", str(out)]) == 2
    assert "K h >= 2" in capsys.readouterr().err
    assert not out.exists()
