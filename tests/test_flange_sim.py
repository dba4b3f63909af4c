"""The simulated pressing experiment of paper 002 (figs. 9-12) and ``forceobs flange``.

Ground truth: the drift rate an uncompensated loop must show, derived by hand from the sensor
compliance, the lever and the robot lag; the paper's claims (drifts removed by eq. 28 + 29).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from forceobs.cli import main
from forceobs.errors import InvalidParameter
from forceobs.sim.rigs import (
    FlangeSimConfig,
    default_robot,
    default_sensor,
    drift_table,
    run_experiment,
    simulate_flange,
)

CFG = FlangeSimConfig(duration=2.5)


@pytest.fixture(scope="module")
def surface_runs():
    return run_experiment(CFG, scenarios=("surface",), robot=default_robot(),
                          sensor=default_sensor())


def test_uncompensated_drift_rate_matches_hand_estimate(surface_runs):
    run = surface_runs[("surface", "none")]
    # rotational deflection of a pure pressing force on the lever d = (-0.25, 0, 0.35) m:
    # m_y = d_z f_x - d_x f_z = -0.25 * 80 N m, beta = m_y / k_beta with k_beta = 3 r^2 s_x
    k_beta = 3 * 0.25**2 * (1200.0 / (6 * 2e-3))
    beta_def = -0.25 * 80.0 / k_beta
    kappa = 1 - np.exp(-CFG.dt / CFG.robot_lag)
    rate = kappa * beta_def / CFG.dt                       # the loop adds kappa * beta per step
    i = run.settle_index()
    slope = np.polyfit(run.t[i:], run.desired_rotation[i:, 1], 1)[0]
    assert slope == pytest.approx(rate, rel=0.1)
    assert np.mean(run.delta[run.contact]) > 0.95           # point-surface contact flagged
    # the translational drift follows from the lever: x moves by d_z * beta each step
    slope_x = np.polyfit(run.t[i:], run.desired_position[i:, 0], 1)[0]
    assert slope_x == pytest.approx(0.35 * rate, rel=0.15)


def test_compensations_remove_the_drift(surface_runs):
    rows = {r["variant"]: r for r in drift_table(surface_runs)}
    assert abs(rows["none"]["beta_mrad"]) > 5 and abs(rows["none"]["x_mm"]) > 1.5
    for v in ("rotation", "translation", "nominal"):
        assert rows[v]["beta_ratio"] < 0.05, v                 # eq. (28) / (30)
    for v in ("translation", "nominal"):
        assert rows[v]["x_ratio"] < 0.05, v                    # eq. (29)
    assert rows["rotation"]["x_ratio"] > 0.5                   # (28) alone leaves the x drift
    real = surface_runs[("surface", "nominal")].real_rotation[-1, 1]
    held = surface_runs[("surface", "translation")].real_rotation[-1, 1]
    assert abs(real) < 0.1 * abs(held)                         # eq. (30): real tool nominal
    assert abs(held) == pytest.approx(0.25 * 80 / (3 * 0.25**2 * 1e5), rel=0.05)   # ~1 mrad
    force = surface_runs[("surface", "translation")].force[-1]
    assert -force[2] == pytest.approx(80.0, rel=0.03)


def test_hole_limits_the_drift_and_twist_method_works():
    cfg = replace(CFG, scenario="hole", method="twist")
    none = simulate_flange(cfg, "none")
    comp = simulate_flange(cfg, "translation")
    assert abs(none.desired_position[-1, 0]) < CFG.backlash + 2e-4     # limited by the play
    assert abs(comp.drift()["beta"]) < 0.05 * abs(none.drift()["beta"])


def test_full_contact_with_torque_is_not_point_surface():
    run = simulate_flange(replace(CFG, scenario="full", offset="tcp"), "nominal")
    loaded = run.torque > 2.0
    assert loaded[:20].all()                                 # the misaligned fit loads a torque
    assert run.delta.max() < 0.1                             # ... and delta stays low, also later
    assert -run.force[-1, 2] == pytest.approx(80.0, rel=0.05)
    assert run.real_rotation[-1, 1] == pytest.approx(4e-3, rel=0.05)   # tool follows the object


def test_bad_settings_are_rejected():
    with pytest.raises(InvalidParameter, match="scenario"):
        simulate_flange(replace(CFG, scenario="wall"))
    with pytest.raises(InvalidParameter, match="variant"):
        simulate_flange(CFG, "everything")
    with pytest.raises(InvalidParameter, match="force"):
        simulate_flange(replace(CFG, force=float("nan")))
    with pytest.raises(InvalidParameter, match="noise"):
        simulate_flange(replace(CFG, noise=(float("nan"), 1e-6)))
    with pytest.raises(InvalidParameter, match="bias"):
        simulate_flange(replace(CFG, bias=(0.0,) * 5))


@pytest.mark.slow
def test_cli_design_and_demo(tmp_path, capsys):
    assert main(["flange", "design", "--json", "--radius", "0.2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["moment_factors"] == pytest.approx([6, 3, 3]) and out["yz_isotropic"]
    dest = tmp_path / "demo"
    assert main(["flange", "demo", "--duration", "0.6", "--out", str(dest)]) == 0
    for name in ("flange_surface.png", "flange_hole.png", "flange_detection.png", "runs.npz",
                 "summary.json", "report.md"):
        assert (dest / name).stat().st_size > 0
    summary = json.loads((dest / "summary.json").read_text())
    assert len(summary["drift"]) == 8
    with np.load(dest / "runs.npz", allow_pickle=False) as z:
        assert z["surface/none/t"].shape == z["surface/none/delta"].shape


def test_cli_bad_input_exits_2_without_output(tmp_path, capsys):
    dest = tmp_path / "bad"
    assert main(["flange", "demo", "--duration", "-1", "--out", str(dest)]) == 2
    assert "duration" in capsys.readouterr().err
    assert not dest.exists()
    assert main(["flange", "design", "--radius", "0"]) == 2
    taken = tmp_path / "a_file"
    taken.write_text("keep")
    capsys.readouterr()
    assert main(["flange", "demo", "--duration", "0.6", "--out", str(taken)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and taken.read_text() == "keep"


def test_cli_subprocess():
    res = subprocess.run([sys.executable, "-m", "forceobs", "flange", "design"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "isotropic" in res.stdout
