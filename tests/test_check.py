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
