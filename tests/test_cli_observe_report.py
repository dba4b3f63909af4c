"""``forceobs observe --plot/--report``: a figure and a page of the run, on an RK4 plant pushed
by a constant tool force written in the tests (groundtruth.py)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from groundtruth import moving_torque, simulate_rk4

import forceobs
from forceobs.cli import main

FORCE = np.array([2.0, 1.0, -5.0])


@pytest.fixture(scope="module")
def run(tmp_path_factory, ulna7):
    q0 = ulna7.neutral() + np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])
    sim = simulate_rk4(ulna7.model, q0, moving_torque(ulna7.model, amplitude=0.2, settle=True),
                       duration=1.0, control_dt=2e-3, substeps=4, frame_id=ulna7.frame_id("tool"),
                       wrench=np.r_[FORCE, 0, 0, 0])
    log = forceobs.JointLog(sim["t"], sim["q"], sim["v"], sim["tau"], joint_names=ulna7.dof_names)
    d = tmp_path_factory.mktemp("report")
    return {"npz": log.save(d / "run.npz"), "csv": log.save(d / "run.csv"), "n": len(sim["t"])}


@pytest.mark.parametrize("fmt", ["npz", "csv"])
def test_plot_and_report_of_a_pushed_run(run, tmp_path, fmt):
    from PIL import Image

    out, png, page = tmp_path / f"est.{fmt}", tmp_path / "est.png", tmp_path / "est.html"
    assert main(["observe", str(run[fmt]), "--robot", "ulna7", "--friction", "none",
                 "--out", str(out), "--plot", str(png), "--report", str(page)]) == 0
    with Image.open(png) as im:
        assert im.size[0] > 600 and im.size[1] > 600
    text = page.read_text()
    assert f"{run['n']} over 1.000 s" in text and "data:image/png;base64," in text
    # the constant 5.48 N push is what the page says the force was (median over the run)
    median = float(re.search(r"median ([0-9.]+) N", text).group(1))
    assert median == pytest.approx(np.linalg.norm(FORCE), rel=0.01)


def test_bad_figure_names_are_refused_before_any_work(run, tmp_path, capsys):
    out = tmp_path / "est.npz"
    for option, name in (("--plot", "est.jpg"), ("--report", "est.png")):
        assert main(["observe", str(run["npz"]), "--robot", "ulna7", "--out", str(out),
                     option, str(tmp_path / name)]) == 2
        assert option in capsys.readouterr().err
        assert not out.exists()


def test_a_failed_figure_leaves_no_estimate(run, tmp_path, capsys, monkeypatch):
    import forceobs.viz.run_report as rr

    def boom(*a, **k):
        raise forceobs.ForceobsError("the figure failed")

    monkeypatch.setattr(rr, "estimate_figure", boom)
    out = tmp_path / "est.npz"
    assert main(["observe", str(run["npz"]), "--robot", "ulna7", "--out", str(out),
                 "--plot", str(tmp_path / "p.png")]) == 2
    assert "the figure failed" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "p.png").exists()
