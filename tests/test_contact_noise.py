"""The residual's noise estimate (``noise_sigma``) against the noise the test itself puts in.

A log of the exact model along a smooth motion (``tau`` from Pinocchio's RNEA, no friction) is
observed twice: clean, and with noise added to its velocity, its torque, its position
(quantised like an encoder) or all three. The residual's actual noise is the standard deviation
of the difference of the two residuals after the filter's start-up; the estimate sees only the
noisy residual (model and sampling error included).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import InvalidParameter
from forceobs.io.log import JointLog
from forceobs.observers import estimate_residual
from forceobs.observers.noise import clipped_sigma, noise_sigma

STEP = 2 * np.pi / 2 ** 14          # an encoder count (14 bit), rad
V_STD, TAU_STD = 1e-3, 0.05         # rad/s, N m


@pytest.fixture(scope="module")
def clean(ulna7):
    dt = 1e-3
    t = np.arange(0.0, 6.0, dt)
    rng = np.random.default_rng(3)
    amp = rng.uniform(0.2, 0.4, ulna7.nv)
    w = rng.uniform(1.0, 2.5, ulna7.nv)
    ph = rng.uniform(0, 2 * np.pi, ulna7.nv)
    arg = np.outer(t, w) + ph
    q, v, a = amp * np.sin(arg), amp * w * np.cos(arg), -amp * w ** 2 * np.sin(arg)
    model, data = ulna7.model, ulna7.model.createData()
    tau = np.array([pin.rnea(model, data, q[k], v[k], a[k]) for k in range(len(t))])
    return t, q, v, tau


def _noisy(clean, case: str, seed: int):
    t, q, v, tau = clean
    rng = np.random.default_rng(seed)
    if case in ("position", "all"):
        q = np.round(q / STEP) * STEP
    if case in ("velocity", "all"):
        v = v + rng.normal(0.0, V_STD, v.shape)
    if case in ("torque", "all"):
        tau = tau + rng.normal(0.0, TAU_STD, tau.shape)
    return JointLog(t, q, v, tau)


@pytest.mark.parametrize("gain", [50.0, 1000.0])
@pytest.mark.parametrize("case", ["velocity", "torque", "position", "all"])
def test_noise_estimate_is_the_residuals_noise(ulna7, clean, case, gain) -> None:
    t = clean[0]
    r0 = estimate_residual(ulna7, JointLog(*clean), gain=gain, friction=None)
    log = _noisy(clean, case, seed=11)
    r = estimate_residual(ulna7, log, gain=gain, friction=None)
    start = int(10.0 / (gain * 1e-3)) + 1            # ten time constants
    actual = np.std((r - r0)[start:], axis=0)
    est = noise_sigma(r, t, gain)
    np.testing.assert_allclose(est / actual, 1.0, atol=0.1)


def test_velocity_noise_reaches_the_residual_as_a_difference(ulna7, clean) -> None:
    """Hand-derived: white velocity noise s_v gives var r = ((1 - a) / h)^2 2 / (1 + a) M^2 s_v^2
    (p = M v enters as p+ - p); on a joint whose inertia barely changes the estimate gives it."""
    t = clean[0]
    gain, h = 50.0, 1e-3
    log = _noisy(clean, "velocity", seed=5)
    r = estimate_residual(ulna7, log, gain=gain, friction=None)
    a = np.exp(-gain * h)
    M = np.array([pin.crba(ulna7.model, ulna7.model.createData(), q) for q in clean[1][::50]])
    M = 0.5 * (M + M.transpose(0, 2, 1))
    m2 = np.mean(M ** 2, axis=0)
    expect = np.sqrt(((1 - a) / h) ** 2 * 2 / (1 + a) * (m2 @ np.full(ulna7.nv, V_STD ** 2)))
    np.testing.assert_allclose(noise_sigma(r, t, gain), expect, rtol=0.1)
    # twice the torque-noise formula's share would have been far off: not a loose check
    assert (noise_sigma(r, t, gain) < 1.3 * expect).all()


def test_forward_euler_observer(ulna7, clean) -> None:
    t = clean[0]
    gain = 1500.0                                    # K h = 1.5: the alternating pole
    r0 = estimate_residual(ulna7, JointLog(*clean), gain=gain, friction=None, method="euler")
    r = estimate_residual(ulna7, _noisy(clean, "all", seed=2), gain=gain, friction=None,
                          method="euler")
    actual = np.std((r - r0)[50:], axis=0)
    np.testing.assert_allclose(noise_sigma(r, t, gain, method="euler") / actual, 1.0, atol=0.1)


def test_contact_does_not_move_the_estimate(ulna7, clean) -> None:
    """A 1 s push of 20 N m on every joint (a ramp of 0.1 s each way) changes the estimate by
    a few per cent only."""
    t, q, v, tau = clean
    log = _noisy(clean, "all", seed=4)
    push = np.clip(np.minimum(t - 2.0, 3.0 - t) / 0.1, 0.0, 1.0)[:, None] * 20.0
    pushed = JointLog(t, log.q, log.v, log.tau - push)
    gain = 50.0
    s0 = noise_sigma(estimate_residual(ulna7, log, gain=gain, friction=None), t, gain)
    s1 = noise_sigma(estimate_residual(ulna7, pushed, gain=gain, friction=None), t, gain)
    np.testing.assert_allclose(s1 / s0, 1.0, atol=0.05)


def test_clipped_sigma() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 2.0, 20000)
    assert clipped_sigma(x) == pytest.approx(2.0, rel=0.02)
    # uniform (a quantisation error): the MAD would say 0.866 of it
    u = rng.uniform(-0.5, 0.5, 20000)
    assert clipped_sigma(u) == pytest.approx(np.sqrt(1 / 12), rel=0.02)
    # sparse large values are left out
    y = x.copy()
    y[:400] += 500.0
    assert clipped_sigma(y) == pytest.approx(2.0, rel=0.03)


def test_too_short_for_the_gain(ulna7, clean) -> None:
    t = clean[0][:100]
    r = np.zeros((100, ulna7.nv))
    with pytest.raises(InvalidParameter, match="samples to measure its noise at gain 1"):
        noise_sigma(r, t, 1.0)
    with pytest.raises(InvalidParameter, match="method"):
        noise_sigma(r, t, 1000.0, method="rk4")


def test_innovation_noise_predicts_other_gains(ulna7, clean) -> None:
    """Measured once (at K = 100 and an eighth of it), the white and differenced parts give
    the residual's noise at other gains (``--gain auto`` picks among them)."""
    from forceobs.observers.momentum import MomentumTerms, momentum_increments
    from forceobs.observers.noise import InnovationNoise

    t = clean[0]
    log = _noisy(clean, "all", seed=8)
    terms = MomentumTerms.compute(ulna7, log.q, log.v)
    dy = momentum_increments(terms, t, log.v, log.tau, None)
    measured = InnovationNoise.measure(dy / 1e-3, 1e-3, 100.0)
    assert (measured.white > 0).all() and (measured.differenced > 0).all()
    for gain in (20.0, 100.0, 400.0):
        r0 = estimate_residual(ulna7, JointLog(*clean), gain=gain, friction=None)
        r = estimate_residual(ulna7, log, gain=gain, friction=None)
        actual = np.std((r - r0)[int(10.0 / (gain * 1e-3)) + 1:], axis=0)
        np.testing.assert_allclose(measured.sigma(gain) / actual, 1.0, atol=0.15)
