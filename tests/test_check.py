"""``forceobs check``: one line per check, exit 0 fit / 1 something wrong / 2 usage error.

Ground truth: logs made in the test from an analytic joint trajectory with the exact inverse
dynamics of the model (Pinocchio RNEA), then broken on purpose in one known way each.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.cli import main
from forceobs.observers.preflight import preflight


def good_log(robot, rng, duration=4.0, dt=1e-3):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    w = 2 * np.pi * np.linspace(0.2, 0.5, robot.nv)
    amp = 0.3
    q0 = robot.neutral() + np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])[: robot.nv]
    q = q0 + amp * np.sin(np.outer(t, w))
    v = amp * w * np.cos(np.outer(t, w))
    a = -amp * w ** 2 * np.sin(np.outer(t, w))
    data = robot.model.createData()
    tau = np.array([pin.rnea(robot.model, data, qi, vi, ai)
                    for qi, vi, ai in zip(q, v, a, strict=True)])
    v_meas = v + 1e-4 * rng.standard_normal(v.shape)
    tau_meas = tau + 1e-3 * rng.standard_normal(v.shape)
    return forceobs.JointLog(t, q, v_meas, tau_meas, joint_names=robot.dof_names)


def lines(capsys):
    out = capsys.readouterr().out.splitlines()
    return {ln.split()[1]: ln.split()[0] for ln in out}, out


@pytest.fixture(scope="module")
def good(ulna7):
    return good_log(ulna7, np.random.default_rng(3))


def run_check(tmp_path, log, *extra):
    path = log.save(tmp_path / "log.npz")
    return main(["check", str(path), "--robot", "ulna7", "--friction", "none",
                 "--torque-hold", "linear", *extra])


def test_a_clean_log_passes(good, tmp_path, capsys):
    assert run_check(tmp_path, good) == 0
    levels, out = lines(capsys)
    assert set(levels) >= {"joints", "clock", "repeats", "velocity", "saturation", "frozen",
                           "ghost", "gain"}
    assert all(v == "ok" for v in levels.values()), out
    ghost = [ln for ln in out if ln.split()[1] == "ghost"][0]
    assert float(ghost.split()[2]) < 0.05          # exact model: only noise and the hold


def test_report_api(ulna7, good):
    rep = preflight(ulna7, good, friction=None, torque_hold="linear")
    assert rep.ok and rep.suggested_gain.shape == (7,) and rep.ghost < 0.05


def _broken(good, **kw):
    arrays = {k: getattr(good, k).copy() for k in ("t", "q", "v", "tau")}
    arrays.update(kw)
    return forceobs.JointLog(**arrays, joint_names=good.joint_names)


@pytest.mark.parametrize("what, check, word", [
    ("degrees", "velocity", "degrees"),
    ("frozen", "frozen", "tau joint3"),
    ("clipped", "saturation", "tau joint2"),
    ("gap", "clock", "gap"),
    ("model", "ghost", "limit 5 N"),
])
def test_each_fault_is_one_problem_line(good, tmp_path, capsys, what, check, word):
    v, tau, t = good.v.copy(), good.tau.copy(), good.t.copy()
    if what == "degrees":
        v[:, 4] = np.degrees(v[:, 4])
    elif what == "frozen":
        tau[1000:1500, 2] = tau[1000, 2]
    elif what == "clipped":
        lim = np.quantile(tau[:, 1], 0.95)
        tau[:, 1] = np.minimum(tau[:, 1], lim)
    elif what == "gap":
        t[2000:] += 0.05
    elif what == "model":
        tau[:, 1] += 20.0                          # 20 N m the model does not explain
    assert run_check(tmp_path, _broken(good, v=v, tau=tau, t=t)) == 1
    levels, out = lines(capsys)
    assert levels[check] == "problem", out
    assert word in [ln for ln in out if ln.split()[1] == check][0]
    if what != "degrees":          # v in degrees also passes the velocity limit and breaks p = M v
        assert sum(v == "problem" for v in levels.values()) == 1, out


def test_a_log_of_another_robot_is_a_finding(good, tmp_path, capsys):
    path = good.save(tmp_path / "log.npz")
    assert main(["check", str(path), "--robot", "panda"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("problem joints") and "panda_joint1" in out


def test_usage_errors_exit_2(good, tmp_path, capsys):
    path = good.save(tmp_path / "log.npz")
    for bad in (["--max-ghost", "0"], ["--free", "a:b"], ["--gain", "-3"],
                ["--bandwidth", "900"]):
        assert main(["check", str(path), "--robot", "ulna7", *bad]) == 2
        assert "error" in capsys.readouterr().err


def singular_start_log(rng):
    """UR10e stretched straight up (force condition ~1e4 at tool0) for the first 4 s while the
    base turns, then the elbow bends away from the singularity; exact inverse dynamics."""
    robot = forceobs.load_robot("ur10e")
    dt = 0.01
    t = np.arange(801) * dt
    q = np.tile([0.0, -np.pi / 2, 1e-3, -np.pi / 2, 1e-3, 0.0], (len(t), 1))
    v, a = np.zeros_like(q), np.zeros_like(q)
    q[:, 0], v[:, 0], a[:, 0] = 0.3 * np.sin(t), 0.3 * np.cos(t), -0.3 * np.sin(t)
    for j in (1, 3, 4, 5):                 # small motions: no channel is frozen
        q[:, j] += 1e-3 * np.sin(t + j)
        v[:, j], a[:, j] = 1e-3 * np.cos(t + j), -1e-3 * np.sin(t + j)
    s = np.clip(t - 4.0, 0, None)
    q[:, 2] += 0.1 * s ** 2
    v[:, 2], a[:, 2] = 0.2 * s, np.where(t > 4.0, 0.2, 0.0)
    tau = robot.dynamics.rnea_batch(q, v, a)
    log = forceobs.JointLog(t, q, v + 1e-3 * rng.standard_normal(v.shape),
                            tau + 1e-2 * rng.standard_normal(v.shape),
                            joint_names=robot.dof_names)
    return robot, log


def test_a_singular_stretch_is_named_not_nan(tmp_path, capsys):
    """Issue 23: a stretch whose every sample is near a singular pose has no ghost figure:
    check says so with the condition (exit 1), --gain auto says so too; no 'nan N'."""
    robot, log = singular_start_log(np.random.default_rng(5))
    path = log.save(tmp_path / "sing.npz")
    assert main(["check", str(path), "--robot", "ur10e", "--friction", "none"]) == 1
    out = capsys.readouterr().out
    ghost = [ln for ln in out.splitlines() if ln.split()[1] == "ghost"][0]
    assert ghost.startswith("problem") and "singular" in ghost and "nan" not in ghost
    cond = float(ghost.split("condition >= ")[1].split(",")[0])
    assert cond > 1e3                              # the stretched-up arm, not a rounding
    assert main(["observe", str(path), "--robot", "ur10e", "--friction", "none", "--gain",
                 "auto", "--out", str(tmp_path / "est.npz")]) == 0
    err = capsys.readouterr().err
    assert "singular" in err and "nan" not in err
    # away from the singularity (the elbow bent after 4 s) the figure is there
    assert main(["check", str(path), "--robot", "ur10e", "--friction", "none",
                 "--free", "5:8"]) == 0
    ghost = [ln for ln in capsys.readouterr().out.splitlines() if ln.split()[1] == "ghost"][0]
    assert ghost.startswith("ok") and "a joint faster than 0.01 rad/s" in ghost
