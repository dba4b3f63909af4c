"""Adaptive Coulomb estimate and the end-to-end ghost force with identified friction."""

from __future__ import annotations

import numpy as np
import pytest
from test_friction_id import NOISE, excitation, simulate_free

from forceobs.identification.friction_id import identify_friction
from forceobs.identification.online import AdaptiveCoulomb, adapt_coulomb
from forceobs.observers import estimate_residual, estimate_wrench


@pytest.fixture(scope="module")
def free_run(ulna7):
    return simulate_free(ulna7, excitation(ulna7), 4.0, ulna7.friction, noise=NOISE, seed=5)


def test_online_coulomb_converges_on_free_motion(ulna7, free_run) -> None:
    out = adapt_coulomb(ulna7, free_run, fc0=2.0)  # start 33 % low
    final = out.Fc[-1]
    np.testing.assert_allclose(final, 3.0, rtol=0.05)
    # it really learned: from 2.0 to near 3 N m, monotone on average
    assert (out.Fc[len(out.t) // 4] > 2.3).all()
    assert isinstance(out.model.Fc, np.ndarray) and out.held.any()


def test_online_coulomb_holds_still_in_contact(ulna7) -> None:
    def push(t):  # 6 N m on every joint between 0.8 s and 1.3 s
        return np.full(7, 6.0) if 0.8 <= t < 1.3 else np.zeros(7)

    log = simulate_free(ulna7, excitation(ulna7), 3.0, ulna7.friction, noise=NOISE, seed=6,
                        tau_ext=push)
    out = adapt_coulomb(ulna7, log, fc0=2.0, contact_threshold=2.5)
    k0, k1 = np.searchsorted(out.t, [0.81, 1.3])
    # unconverged at contact start (about 2.5 N m), frozen while touched, converging after
    assert (out.Fc[k0] < 2.95).all()
    np.testing.assert_array_equal(out.Fc[k0], out.Fc[k1])
    np.testing.assert_allclose(out.Fc[-1], 3.0, rtol=0.05)
    # without the contact hold the push corrupts the estimate
    loose = adapt_coulomb(ulna7, log, fc0=2.0)
    assert np.abs(loose.Fc[k1] - loose.Fc[k0]).max() > 0.3


def test_streaming_matches_batch(ulna7, free_run) -> None:
    est = AdaptiveCoulomb(ulna7, fc0=2.0)
    for k in range(500):
        fc = est.update(free_run.t[k], free_run.q[k], free_run.v[k], free_run.tau[k])
    batch = adapt_coulomb(ulna7, free_run.slice(0, 500), fc0=2.0)
    np.testing.assert_allclose(fc, batch.Fc[-1], rtol=1e-12)


def test_identified_friction_removes_the_ghost_force(ulna7) -> None:
    """Identify on one free run, observe another: the ghost force drops at least 10x."""
    ident = identify_friction(ulna7, simulate_free(ulna7, excitation(ulna7, seed=1), 4.0,
                                                   ulna7.friction, noise=NOISE, seed=7))
    # the observed run is noise-free: the ghost force is then the model error alone (sensor
    # noise through K = 1000 would add a floor of its own that no friction model removes)
    run = simulate_free(ulna7, excitation(ulna7), 4.0, ulna7.friction)
    ghost = {}
    for name, fr in (("none", None), ("identified", ident.model)):
        r = estimate_residual(ulna7, run, gain=1000.0, friction=fr)
        est = estimate_wrench(ulna7, run.q, r, components="force")
        ok = (run.t > 0.05) & (est.condition < 1e3)  # away from the start and singularities
        ghost[name] = float(np.sqrt(np.mean(np.sum(est.values[ok] ** 2, axis=1))))
    print(ghost)
    assert ghost["none"] > 10 * ghost["identified"], ghost
