"""``forceobs detect`` end to end on a log with a known push (built from the true dynamics)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_contact_detect import make_log

import forceobs
from forceobs.cli import main
from forceobs.sensitivity import perturb


@pytest.fixture(scope="module")
def push_log(tmp_path_factory):
    arm = forceobs.load_robot("ulna7")
    true_robot = perturb.with_inertia_changes(arm, [(p, 0.03) for p in perturb.link_parts(arm)])
    true_fr = arm.friction.scaled(fc=1.05, fv=0.95)
    push = (5, np.array([0.0, 0.04, 0.06]), np.array([20.0, -25.0, 10.0]), 1.5, 2.5)
    log = make_log(arm, true_robot, true_fr, push=push, T=3.5,
                   rng=np.random.default_rng(7), tau_std=0.05)
    path = tmp_path_factory.mktemp("detect") / "push.npz"
    log.save(path)
    return path, log


ARGS = ["--robot", "ulna7", "--gain", "50", "--torque-hold", "linear"]


def test_detect_writes_per_sample_results_and_a_summary(push_log, tmp_path, capsys) -> None:
    path, log = push_log
    out, fig = tmp_path / "det.npz", tmp_path / "det.png"
    assert main(["detect", str(path), *ARGS, "--out", str(out), "--plot", str(fig)]) == 0
    text = capsys.readouterr().out
    assert "1 alarm event(s)" in text
    assert "1 contact window(s), 0 missed" in text
    assert "0 false alarm event(s)" in text
    with np.load(out, allow_pickle=False) as z:
        detected, onset, link, conf = z["detected"], z["onset"], z["link"], z["confidence"]
        settings = json.loads(str(z["settings"]))
        assert z["bound"].shape == z["residual"].shape == (len(log), 7)
    assert onset.sum() == 1
    t_on = log.t[np.argmax(onset)]
    assert 1.5 <= t_on < 1.6                               # detection delay under 0.1 s
    assert not detected[log.t < 1.5].any()
    assert (link[detected & log.contact] == 5).mean() > 0.95
    assert (link[~detected] == -1).all() and (conf[~detected] == 0).all()
    assert settings["score"]["missed"] == 0
    assert settings["link_names"][5] == "link5"
    assert fig.stat().st_size > 10_000


def test_detect_csv(push_log, tmp_path) -> None:
    path, log = push_log
    out = tmp_path / "det.csv"
    assert main(["detect", str(path), *ARGS, "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    header = lines[1].split(",")
    assert header[:5] == ["t", "detected", "onset", "link", "confidence"]
    data = np.loadtxt(out, delimiter=",", skiprows=2)
    assert data.shape == (len(log), 5 + 14)
    assert data[:, 2].sum() == 1


@pytest.mark.parametrize(("extra", "needle"), [
    (["--coulomb", "-5"], "--coulomb"),
    (["--mass", "nan"], "--mass"),
    (["--rotor", "-1"], "--rotor"),
    (["--still-velocity", "-1"], "--still-velocity"),
    (["--min-samples", "0"], "--min-samples"),
    (["--plot", "fig.jpg"], "--plot"),
    (["--intervals", "missing.json"], "missing.json"),
])
def test_bad_options_exit_2_without_output(push_log, tmp_path, capsys, extra, needle) -> None:
    path, _ = push_log
    out = tmp_path / "det.npz"
    assert main(["detect", str(path), *ARGS, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not out.exists()


def test_bad_out_suffix(push_log, tmp_path, capsys) -> None:
    path, _ = push_log
    assert main(["detect", str(path), *ARGS, "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out" in capsys.readouterr().err


def test_plot_without_matplotlib_says_how_and_writes_nothing(push_log, tmp_path, capsys,
                                                             monkeypatch) -> None:
    import forceobs.plotting

    monkeypatch.setattr(forceobs.plotting, "plots_available", lambda: False)
    path, _ = push_log
    out = tmp_path / "det.npz"
    assert main(["detect", str(path), *ARGS, "--out", str(out),
                 "--plot", str(tmp_path / "f.png")]) == 2
    assert "forceobs[plots]" in capsys.readouterr().err
    assert not out.exists()


def test_cli_on_the_real_ur10e_logs(ur10e_data, tmp_path, capsys):
    """From the raw CSVs with CLI options only: one alarm per hand push (hand-counted windows
    202.4-204.0, 205.0-206.7, 208.5-210.4, 212.3-214.3 s), none on the contact-free ptp run."""

    repo = Path(__file__).resolve().parents[1]
    args = ["--columns", str(repo / "robots/ur10e/ur10e_csv.toml"), "--robot", "ur10e",
            "--friction", str(repo / "robots/ur10e/ur10e_friction_smooth.json"), "--gain", "10",
            "--coulomb", "20", "--viscous", "20", "--mass", "10", "--rotor", "20",
            "--offset", "0.5"]
    windows = [(202.4, 204.0), (205.0, 206.7), (208.5, 210.4), (212.3, 214.3)]
    out = tmp_path / "push.npz"
    assert main(["detect", str(ur10e_data / "ur-20_01_22-push_pose_1.csv"), *args,
                 "--out", str(out)]) == 0
    with np.load(out) as z:        # the windows are on the log's own (controller) clock
        t, onset = z["t_log"], z["onset"].astype(bool)
    starts = t[onset]
    assert len(starts) == 4
    assert all(lo <= s <= hi for s, (lo, hi) in zip(starts, windows, strict=True))
    out = tmp_path / "ptp.npz"
    assert main(["detect", str(ur10e_data / "ur-20_01_17-ptp_10_points.csv"), *args,
                 "--out", str(out)]) == 0
    with np.load(out) as z:
        assert not z["detected"].any()

