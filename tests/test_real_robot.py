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


def ghost(est):
    """RMS |f| at tool0 where the force is observable (condition < 20) and no joint sticks."""
    ok = (est["condition"] < 20) & ~(est["residual_uncertainty"] > 0).any(axis=1)
    return float(np.sqrt(np.mean(np.sum(est["force"][ok] ** 2, axis=1)))), ok.mean()


def test_published_model_meets_its_ghost_force_bound(ur10e_data, tmp_path):
    pub, share = ghost(observe(ur10e_data, tmp_path, PTP, "pub.npz", "--robot", "ur10e"))
    nominal, _ = ghost(observe(ur10e_data, tmp_path, PTP, "nom.npz", "--robot",
                               str(ur10e_data / "ur10e.urdf"), "--friction", "ur10e"))
    assert pub <= 9.2 and share > 0.3
    assert nominal > 1.5 * pub


def test_identified_friction_meets_the_bound_too(ur10e_data, tmp_path, capsys):
    fr = tmp_path / "friction.json"
    assert main(["identify", str(ur10e_data / "ur-20_02_10-30sec_12harm.csv"), "--columns",
                 str(COLUMNS), "--robot", "ur10e", "--out", str(fr)]) == 0
    est = observe(ur10e_data, tmp_path, PTP, "id.npz", "--robot", "ur10e", "--friction", str(fr))
    assert ghost(est)[0] <= 9.2
    # at standstill the friction is reported instead of compensated: the band is +-Fc
    band = est["residual_uncertainty"]
    assert ((band == 0) | np.isclose(band, [[14.2, 14.89, 5.703, 2.304, 3.014, 2.501]],
                                     rtol=0.01)).all()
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
