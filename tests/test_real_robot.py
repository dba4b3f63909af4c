"""The real UR10e logs through the CLI: the published model's ghost-force bound (issue 13).

Data: ``../shared/data/ur10e`` (skips without it). Ground truth: the figure the published
identified model gives on the contact-free validation run, 9.2 N (issue 13), against 21 N for
the nominal URDF with the published friction; the pushes of the held-pose log are found from
the joint velocities alone, independently of the force estimate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forceobs.cli import main

COLUMNS = Path(__file__).resolve().parents[1] / "robots" / "ur10e" / "ur10e_csv.toml"
PTP = "ur-20_01_17-ptp_10_points.csv"
DEADBAND = "0.003"        # 10x the velocity noise at the ptp run's stops


def observe(data, tmp_path, log, out, *args):
    path = tmp_path / out
    assert main(["observe", str(data / log), "--columns", str(COLUMNS), *args, "--gain", "auto",
                 "--deadband", DEADBAND, "--out", str(path)]) == 0
    return np.load(path)


def ghost(est, data):
    """RMS |f| at tool0 while the arm moves (a joint faster than 0.01 rad/s in the raw CSV)
    where the force is observable (condition < 20): the issue's mask, computed here."""
    raw = np.loadtxt(data / PTP, delimiter=",")
    ok = (est["condition"] < 20) & (np.abs(raw[:, 7:13]).max(axis=1) > 0.01)
    return float(np.sqrt(np.mean(np.sum(est["force"][ok] ** 2, axis=1)))), ok.mean()


def test_published_model_meets_its_ghost_force_bound(ur10e_data, tmp_path):
    """9.17 N measured (an independent observer on the published model: 9.17 N; the authors'
    figure 9.2 N); the nominal URDF 20.7 N."""
    pub, share = ghost(observe(ur10e_data, tmp_path, PTP, "pub.npz", "--robot", "ur10e"),
                       ur10e_data)
    nominal, _ = ghost(observe(ur10e_data, tmp_path, PTP, "nom.npz", "--robot",
                               str(ur10e_data / "ur10e.urdf"), "--friction", "ur10e"), ur10e_data)
    assert pub <= 9.2 and share > 0.6
    assert nominal > 1.5 * pub


def test_identified_friction_comes_within_five_percent_of_the_bound(ur10e_data, tmp_path,
                                                                    capsys):
    """Friction identified on the excitation run, observed on the ptp run: 9.29 N, 1 % above
    the published model's 9.2 N (fitted down to where a joint may be stuck; the excitation
    moves slowly too briefly to pin the slow friction the ptp run visits)."""
    fr = tmp_path / "friction.json"
    assert main(["identify", str(ur10e_data / "ur-20_02_10-30sec_12harm.csv"), "--columns",
                 str(COLUMNS), "--robot", "ur10e", "--out", str(fr)]) == 0
    est = observe(ur10e_data, tmp_path, PTP, "id.npz", "--robot", "ur10e", "--friction", str(fr))
    assert ghost(est, ur10e_data)[0] <= 1.02 * 9.2
    # at standstill (every joint slower than the deadband) the band is +-Fc plus the model error
    raw = np.loadtxt(ur10e_data / PTP, delimiter=",")
    rest = (np.abs(raw[:, 7:13]) < float(DEADBAND)).all(axis=1)
    fc = np.array([13.99, 14.52, 5.438, 2.247, 2.931, 2.497])
    rms = np.array([1.81, 3.16, 1.59, 0.439, 0.378, 0.263])     # the fit residual, printed
    assert np.allclose(est["residual_uncertainty"][rest], fc + 1.96 * rms, rtol=0.01)
    assert "corr(Fc, Fv)" in capsys.readouterr().out


def test_every_push_stands_out(ur10e_data, tmp_path):
    est = observe(ur10e_data, tmp_path, "ur-20_01_22-push_pose_1.csv", "push.npz",
                  "--robot", "ur10e", "--free", "14:18")
    raw = np.loadtxt(ur10e_data / "ur-20_01_22-push_pose_1.csv", delimiter=",")
    t = raw[:, 0] - raw[0, 0]
    moving = np.abs(raw[:, 7:13]).max(axis=1) > 1e-3      # the arm yields to a push
    idx = np.flatnonzero(moving)
    pushes = [g for g in np.split(idx, np.flatnonzero(np.diff(t[idx]) > 0.3) + 1)
              if t[g[-1]] - t[g[0]] > 0.2]
    assert len(pushes) == 4
    f = est["force"]
    quiet = f[t > 14.0]                                   # after the last push
    noise = np.sqrt(np.mean(np.sum((quiet - quiet.mean(axis=0)) ** 2, axis=1)))
    rises = []
    for g in pushes:
        # static friction holds the arm before it yields: the force rises up to 1 s earlier
        a, b = t[g[0]], t[g[-1]]
        before = f[(t > a - 1.6) & (t < a - 1.1)].mean(axis=0)
        rises.append(np.linalg.norm(f[(t > a - 1.1) & (t <= b)] - before, axis=1).max())
    assert min(rises) > 20.0 and min(rises) > 5 * noise, (rises, noise)


def test_force_band_covers_the_ghost_on_a_held_out_run(ur10e_data, tmp_path):
    """Friction identified on the excitation, its fit residual as the model error: on the ptp
    run (held out) the per-sample band holds the ghost force on >= 90 % of the observable
    samples, moving and at standstill (measured 91 % and 99.9 %)."""
    fr = tmp_path / "friction.json"
    assert main(["identify", str(ur10e_data / "ur-20_02_10-30sec_12harm.csv"), "--columns",
                 str(COLUMNS), "--robot", "ur10e", "--out", str(fr)]) == 0
    est = observe(ur10e_data, tmp_path, PTP, "id.npz", "--robot", "ur10e", "--friction", str(fr))
    raw = np.loadtxt(ur10e_data / PTP, delimiter=",")
    moving = np.abs(raw[:, 7:13]).max(axis=1) > 0.01
    ok = est["condition"] < 20
    inside = (np.abs(est["force"]) <= est["force_uncertainty"]).all(axis=1)
    assert inside[ok & moving].mean() >= 0.9 and inside[ok & ~moving].mean() >= 0.9
