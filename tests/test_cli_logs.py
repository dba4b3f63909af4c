"""Logs as they come at the command line: repeats reported, names checked, one shared option."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from forceobs import JointLog
from forceobs.cli import main


@pytest.fixture(scope="module")
def rest_log(pendulum):
    """The double pendulum held still by its gravity torque (residual zero by construction)."""
    q = np.array([0.4, -0.9])
    model = pin.buildModelFromUrdf(str(pendulum.urdf_path))  # Pinocchio itself, not forceobs
    g = pin.computeGeneralizedGravity(model, model.createData(), q)
    n = 300
    return np.arange(n) * 0.002, np.tile(q, (n, 1)), np.zeros((n, 2)), np.tile(g, (n, 1))


def test_repeats_reported_on_stderr_and_in_settings(tmp_path, rest_log, capsys):
    t, q, v, tau = rest_log
    t = t.copy()
    t[[10, 11, 50]] = t[[9, 9, 49]]  # three repeats, the clock otherwise uneven-free
    path = tmp_path / "rep.csv"
    header = "t,q_joint2,q_joint1,v_joint2,v_joint1,tau_joint2,tau_joint1"
    data = np.column_stack([t, q[:, ::-1], v[:, ::-1], tau[:, ::-1]])
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.17g")
    out = tmp_path / "est.npz"
    rc = main(["observe", str(path), "--robot", "double_pendulum", "--friction", "none",
               "--gain", "20", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "dropped 3 of 300 samples repeating the time stamp" in err
    with np.load(out) as est:
        assert len(est["t"]) == 297 and np.abs(est["residual"]).max() < 1e-9
        src = json.loads(str(est["settings"]))["log_source"]
    assert src["repeats_dropped"] == 3 and src["joints"] == "matched by name"


def test_misspelled_header_exits_2_naming_the_joint(tmp_path, rest_log, capsys):
    t, q, v, tau = rest_log
    path = tmp_path / "typo.csv"
    header = "t,q_joint1,q_jiont2,v_joint1,v_jiont2,tau_joint1,tau_jiont2"
    np.savetxt(path, np.column_stack([t, q, v, tau]), delimiter=",", header=header,
               comments="", fmt="%.17g")
    for cmd in (["observe"], ["identify"]):
        out = tmp_path / ("o.npz" if cmd == ["observe"] else "f.json")
        rc = main([*cmd, str(path), "--robot", "double_pendulum", "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
        assert "'jiont2' (closest: joint2" in err and not out.exists()


def test_log_options_that_do_not_fit_the_file(tmp_path, rest_log, capsys):
    t, q, v, tau = rest_log
    JointLog(t, q, v, tau).save(tmp_path / "run.npz")
    rc = main(["observe", str(tmp_path / "run.npz"), "--robot", "double_pendulum", "--topic",
               "/joint_states", "--out", str(tmp_path / "o.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and "--topic '/joint_states' is for ROS 2 bags" in err
    rc = main(["view", str(tmp_path / "run.npz"), "--robot", "ulna7", "--html",
               str(tmp_path / "v.html")])
    err = capsys.readouterr().err
    assert rc == 2 and "the log has 2 joints, robot 'ulna7' has 7" in err
