"""``forceobs observe`` end to end on NPZ and CSV logs, and its answers to bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from groundtruth import moving_torque, simulate_rk4

import forceobs
from forceobs.cli import main
from forceobs.friction.law import CoulombViscous

FORCE = np.array([2.0, 1.0, -5.0])


@pytest.fixture(scope="module")
def logs(tmp_path_factory, ulna7):
    fr = CoulombViscous(ulna7.dof_names, 0.0, 1.0)
    q0 = ulna7.neutral() + np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])
    sim = simulate_rk4(ulna7.model, q0, moving_torque(ulna7.model, amplitude=0.2, settle=True),
                       duration=1.0, control_dt=2e-3, substeps=4, frame_id=ulna7.frame_id("tool"),
                       wrench=np.r_[FORCE, 0, 0, 0], friction=fr.torque)
    d = tmp_path_factory.mktemp("logs")
    log = forceobs.JointLog(sim["t"], sim["q"], sim["v"], sim["tau"],
                            joint_names=ulna7.dof_names)
    fr_path = d / "friction.json"
    fr.save(fr_path)
    return {"npz": log.save(d / "run.npz"), "csv": log.save(d / "run.csv"), "friction": fr_path,
            "dir": d}


@pytest.mark.parametrize("fmt", ["npz", "csv"])
def test_observe_end_to_end(logs, tmp_path, fmt, capsys):
    out = tmp_path / f"est.{fmt}"
    rc = main(["observe", str(logs[fmt]), "--robot", "ulna7", "--frame", "tool",
               "--friction", str(logs["friction"]), "--gain", "500", "--out", str(out)])
    assert rc == 0
    if fmt == "npz":
        est = np.load(out, allow_pickle=False)
        force = est["force"]
        settings = json.loads(str(est["settings"]))
        assert settings["gain"] == 500 and settings["reference"] == "local_world_aligned"
        assert est["residual"].shape == (len(force), 7) and est["condition"].shape == (len(force),)
    else:
        lines = out.read_text().splitlines()
        assert lines[0].startswith("# settings:") and lines[1].startswith("t,residual_joint1")
        data = np.loadtxt(out, delimiter=",", skiprows=2)
        force = data[:, 8:11]
    assert np.abs(force[-50:] - FORCE).max() < 1e-3 * np.linalg.norm(FORCE)
    assert "wrote" in capsys.readouterr().err


def test_observe_wrench_in_local_frame(logs, tmp_path, ulna7):
    out = tmp_path / "w.npz"
    assert main(["observe", str(logs["npz"]), "--robot", "ulna7", "--components", "wrench",
                 "--reference", "local", "--friction", str(logs["friction"]),
                 "--out", str(out)]) == 0
    w = np.load(out)["wrench"][-1]
    q = forceobs.load_log(logs["npz"]).q[-1]
    R = ulna7.dynamics.frame_placement(q, "tool").rotation
    assert np.allclose(w[:3], R.T @ FORCE, atol=5e-3) and np.abs(w[3:]).max() < 5e-3


def test_observe_via_subprocess(logs, tmp_path):
    out = tmp_path / "sub.npz"
    res = subprocess.run([sys.executable, "-m", "forceobs", "observe", str(logs["npz"]),
                          "--robot", "ulna7", "--out", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert out.exists()


@pytest.mark.parametrize("args,needle", [
    (["--robot", "ulna8"], "unknown robot 'ulna8'"),
    (["--robot", "ulna7", "--frame", "tol"], "no frame 'tol'"),
    (["--robot", "ulna7", "--gain", "-5"], "gain"),
    (["--robot", "ulna7", "--friction", "nope"], "friction='nope'"),
    (["--robot", "ulna7", "--components", "torque"], "invalid choice"),
    (["--robot", "panda"], "the log has 6 joints, robot 'panda' has 7"),
])
def test_observe_bad_input_exits_2_with_one_line(logs, tmp_path, capsys, args, needle):
    out = tmp_path / "bad.npz"
    log = logs["npz"]
    if "has 7" in needle:  # a 6-DoF log for a 7-DoF robot
        log = tmp_path / "six.npz"
        forceobs.JointLog(np.arange(5.0), np.zeros((5, 6)), np.zeros((5, 6)),
                          np.zeros((5, 6))).save(log)
    rc = main(["observe", str(log), *args, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and needle in err
    assert not out.exists() and not list(tmp_path.glob(".bad*"))


def test_observe_bad_log_names_row(logs, tmp_path, capsys):
    log = forceobs.load_log(logs["npz"])
    log.v[12, 3] = np.nan
    np.savez(tmp_path / "nan.npz", t=log.t, q=log.q, v=log.v, tau=log.tau)
    rc = main(["observe", str(tmp_path / "nan.npz"), "--robot", "ulna7",
               "--out", str(tmp_path / "o.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and "column 'v'" in err and "row 13" in err  # 1-based: index 12
    assert not (tmp_path / "o.npz").exists()
    rc = main(["observe", str(tmp_path / "missing.npz"), "--robot", "ulna7",
               "--out", str(tmp_path / "o.npz")])
    assert rc == 2 and "no such file" in capsys.readouterr().err
    rc = main(["observe", str(logs["npz"]), "--robot", "ulna7", "--out", str(tmp_path / "o.txt")])
    assert rc == 2 and "--out" in capsys.readouterr().err


def test_forward_euler_is_refused_where_it_diverges(logs, tmp_path, capsys):
    # r_k+1 = (1 - K h) r_k + K dy_k is stable iff K h < 2; the log's step is h = 2 ms
    out = tmp_path / "e.npz"
    for gain in ("1000", "10000"):                       # K h = 2 and 20
        rc = main(["observe", str(logs["npz"]), "--robot", "ulna7", "--method", "euler",
                   "--gain", gain, "--friction", str(logs["friction"]), "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and "K h = " in err and "--method exact" in err
        assert not out.exists()
    assert main(["observe", str(logs["npz"]), "--robot", "ulna7", "--method", "euler",
                 "--gain", "900", "--friction", str(logs["friction"]), "--out", str(out)]) == 0
    force = np.load(out)["force"]                        # K h = 1.8: oscillates, converges
    assert np.isfinite(force).all()
    assert np.abs(force[-50:] - FORCE).max() < 1e-2 * np.linalg.norm(FORCE)


def test_non_finite_results_are_never_written(logs, tmp_path, capsys):
    log = forceobs.load_log(logs["npz"])
    log.tau[40:, 2] = 1e308                               # finite, but its momentum overflows
    log.save(tmp_path / "huge.npz")
    out = tmp_path / "e.csv"
    rc = main(["observe", str(tmp_path / "huge.npz"), "--robot", "ulna7", "--out", str(out)])
    err = capsys.readouterr().err
    # refused on reading: beyond 10 x joint3's effort limit (40 N m in ulna7.urdf)
    assert rc == 2 and err.count("\n") == 1 and "column 'tau_joint3', row 41" in err
    assert "400 N m" in err
    assert not out.exists() and not list(tmp_path.glob(".e*"))


def test_observe_says_when_friction_compensation_is_off(logs, tmp_path, capsys):
    out = tmp_path / "e.npz"
    assert main(["observe", str(logs["npz"]), "--robot", "ulna7", "--friction", "none",
                 "--out", str(out)]) == 0
    assert "friction compensation is off (--friction none)" in capsys.readouterr().err
    two = forceobs.load_robot("double_pendulum")          # no friction preset
    n = 50
    forceobs.JointLog(np.arange(n) * 1e-3, np.tile(two.neutral(), (n, 1)), np.zeros((n, 2)),
                      np.zeros((n, 2))).save(tmp_path / "two.npz")
    assert main(["observe", str(tmp_path / "two.npz"), "--robot", "double_pendulum",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "friction compensation is off" in err and "no friction preset" in err
    assert main(["observe", str(logs["npz"]), "--robot", "ulna7", "--out", str(out)]) == 0
    assert "friction compensation is off" not in capsys.readouterr().err


def test_a_frame_on_the_base_is_refused_not_a_zero_force(logs, tmp_path, capsys):
    """No joint moves base_link: a force there never shows in the torques (was: all-zero force
    with an infinite condition number, exit 0)."""
    out = tmp_path / "o.npz"
    for frame in ("base_link", "universe"):
        assert main(["observe", str(logs["npz"]), "--robot", "ulna7", "--frame", frame,
                     "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "fixed to the base" in err[0] and not out.exists()


def test_bandwidth_zero_is_refused_not_the_default(logs, tmp_path, capsys):
    assert main(["observe", str(logs["npz"]), "--robot", "ulna7", "--gain", "auto",
                 "--bandwidth", "0", "--out", str(tmp_path / "o.npz")]) == 2
    assert "bandwidth" in capsys.readouterr().err


def test_a_log_made_with_another_robot_warns(tmp_path, capsys):
    """No joint names, the same joint count, settings naming ulna7: read with panda, a warning
    says so (it used to be accepted without a word)."""
    import json

    n = 200
    t = np.arange(n) * 1e-3
    np.savez(tmp_path / "bare.npz", t=t, q=np.zeros((n, 7)), v=np.zeros((n, 7)),
             tau=np.zeros((n, 7)), settings=json.dumps({"robot": "ulna7"}))
    assert main(["observe", str(tmp_path / "bare.npz"), "--robot", "panda",
                 "--out", str(tmp_path / "o.npz")]) == 0
    err = capsys.readouterr().err
    assert "recorded with robot 'ulna7'" in err and "--robot ulna7" in err
