"""Savitzky-Golay on uneven clocks, against scipy on even clocks and analytic derivatives."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.signal import savgol_filter

from forceobs import JointLog
from forceobs.cli import main
from forceobs.identification.differentiate import Differentiator, local_polynomial
from forceobs.identification.friction_id import identify_friction


def _jittered(n, dt, jitter, seed=0):
    rng = np.random.default_rng(seed)
    return np.cumsum(np.r_[0.0, dt + rng.uniform(-jitter, jitter, n - 1)])


def test_local_polynomial_is_scipy_savgol_on_an_even_clock():
    t = 0.3 + np.arange(400) * 0.01
    x = np.column_stack([np.sin(3 * t), np.exp(0.2 * t)])
    for deriv in (0, 1):
        ref = savgol_filter(x, 21, 3, deriv=deriv, delta=0.01, axis=0, mode="interp")
        got = local_polynomial(x, t, 21, 3, deriv=deriv, chunk=64)
        # measured 1.1e-12 (deriv 1, OpenBLAS unset; 7e-13 Haswell, 8e-13 Prescott)
        np.testing.assert_allclose(got, ref, rtol=0, atol=2e-11)


def test_cubic_is_exact_on_any_clock():
    t = _jittered(300, 0.01, 0.004)  # 6-14 ms steps
    c = np.array([0.5, -1.0, 2.0, -0.7])
    x = c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3
    dx = c[1] + 2 * c[2] * t + 3 * c[3] * t**2
    d = Differentiator("savgol", 0.1, 3)
    np.testing.assert_allclose(d.smooth(x, t), x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(d.derivative(x, t), dx, rtol=0, atol=1e-9)


def test_derivative_on_a_jittered_clock_matches_the_analytic_one():
    """UR10e-like clock (10 ms +-2 ms): within 1e-4 of the slope's amplitude (the window is
    centred in samples, not in time, so the cubic's error is third- rather than fourth-order);
    ignoring the jitter (the even-clock filter on the same samples) is off by 16 %."""
    w = 2 * np.pi * 0.7
    t = _jittered(1500, 0.01, 0.002)
    x, dx = np.sin(w * t), w * np.cos(w * t)
    d = Differentiator("savgol", 0.09, 3)
    err = np.abs(d.derivative(x, t) - dx)[10:-10].max()
    naive = np.abs(d.derivative(x, 0.01) - dx)[10:-10].max()
    assert err < 1e-4 * w
    assert naive > 0.1 * w
    te = np.arange(1500) * 0.01
    # an even clock given as time stamps takes the scipy path: the same numbers
    np.testing.assert_allclose(d.derivative(np.sin(w * te), te),
                               d.derivative(np.sin(w * te), 0.01), rtol=1e-12, atol=1e-12)


def _jittered_friction_log(robot, fc, fv, seed=1):
    """Analytic joint motion on a 1 ms +-0.4 ms clock; tau from Pinocchio's RNEA + friction."""
    t = _jittered(5000, 1e-3, 4e-4, seed)
    j = np.arange(robot.nv)
    amp, w, ph = 0.6 + 0.05 * j, 2 * np.pi * (0.4 + 0.07 * j), 0.3 * j
    q = amp * np.sin(np.outer(t, w) + ph)
    v = amp * w * np.cos(np.outer(t, w) + ph)
    a = -amp * w**2 * np.sin(np.outer(t, w) + ph)
    model = robot.model
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], v[k], a[k]) for k in range(len(t))])
    tau += fc * np.sign(v) + fv * v
    return JointLog(t, q, v, tau, joint_names=robot.dof_names)


def test_identify_on_a_jittered_clock(tmp_path, ulna7, capsys):
    fc = np.array([3.0, 2.5, 2.0, 1.5, 1.0, 0.8, 0.6])
    fv = np.array([2.0, 3.0, 1.0, 1.5, 0.5, 0.4, 0.3])
    log = _jittered_friction_log(ulna7, fc, fv)
    fit = identify_friction(ulna7, log, torque_hold="linear", offset=False)
    np.testing.assert_allclose(fit.model.Fc, fc, rtol=1e-4)
    np.testing.assert_allclose(fit.model.Fv, fv, rtol=1e-4)
    assert fit.settings["clock"]["even"] is False
    assert fit.settings["clock"]["max_dt"] > 1.3e-3
    # the CLI takes the jittered log as it is (it refused "sampling is not uniform" before)
    log.save(tmp_path / "jitter.csv")
    out = tmp_path / "f.json"
    rc = main(["identify", str(tmp_path / "jitter.csv"), "--robot", "ulna7", "--torque-hold",
               "linear", "--no-offset", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert out.is_file()


@pytest.mark.parametrize("bad", ["shape", "order"])
def test_bad_clock(bad):
    d = Differentiator()
    if bad == "shape":
        with pytest.raises(Exception, match="one time stamp per sample"):
            d.derivative(np.zeros(10), np.arange(9.0))
    else:
        with pytest.raises(Exception, match="strictly increasing"):
            d.smooth(np.zeros(10), np.r_[np.arange(5.0), np.arange(5.0)])
