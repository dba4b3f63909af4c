"""One time convention: every command counts from the log's first sample; the log's own clock
is kept (``source["t0"]``, the outputs' ``t_log``)."""

from __future__ import annotations

import numpy as np

import forceobs
from forceobs.cli import main


def _clocked_log(tmp_path, ulna7, t0=1234.5):
    n = 400
    t = t0 + 0.002 * np.arange(n)
    q = np.tile(ulna7.neutral(), (n, 1))
    tau = np.tile(ulna7.dynamics.gravity(q[0]), (n, 1))
    log = forceobs.JointLog(t, q, np.zeros_like(q), tau, joint_names=ulna7.dof_names)
    path = tmp_path / "clock.csv"
    log.save(path)
    return path, t


def test_a_log_on_a_controller_clock_counts_from_its_first_sample(tmp_path, ulna7):
    path, t = _clocked_log(tmp_path, ulna7)
    log = forceobs.load_log(path, ulna7)
    np.testing.assert_allclose(log.t, t - t[0], atol=1e-9)
    assert log.source["t0"] == t[0]
    for fmt in ("npz", "csv"):
        out = tmp_path / f"est.{fmt}"
        assert main(["observe", str(path), "--robot", "ulna7", "--out", str(out)]) == 0
        if fmt == "npz":
            with np.load(out) as d:
                est_t, est_clock = d["t"], d["t_log"]
        else:
            data = np.genfromtxt(out, delimiter=",", names=True, skip_header=1)
            est_t, est_clock = data["t"], data["t_log"]
        np.testing.assert_allclose(est_t, t - t[0], atol=1e-9)
        np.testing.assert_allclose(est_clock, t, atol=1e-6)


def test_a_log_from_zero_gets_no_second_clock(tmp_path, ulna7):
    path, t = _clocked_log(tmp_path, ulna7, t0=0.0)
    out = tmp_path / "est.npz"
    assert main(["observe", str(path), "--robot", "ulna7", "--out", str(out)]) == 0
    with np.load(out) as d:
        assert "t_log" not in d.files
