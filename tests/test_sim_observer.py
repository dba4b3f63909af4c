"""Acceptance: the momentum observer on simulated wipe1/wipe2 logs with exact model knowledge.

Friction: the thesis' Coulomb 3 N m + viscous 3 N m s/rad on every joint, with the sign smoothed
over 0.05 rad/s (see docs/simulator.md: with the exact sign, every joint-velocity reversal between
two 1 ms samples is a friction impulse no sampled observer can know, up to Fc * 1 ms).
"""

from __future__ import annotations

import numpy as np
import pytest

from forceobs.friction.law import CoulombViscous
from forceobs.observers import estimate_residual, estimate_wrench
from forceobs.sim import run_simulation

#: Thesis 001, Table 4.2: E_rms of F_x, F_y, F_z in N (K = 1000, h = 1 ms, forward Euler).
TABLE_4_2 = {"wipe1": (0.0502, 0.0500, 0.0128), "wipe2": (0.0500, 0.0500, 0.0118)}


@pytest.fixture(scope="module", params=["wipe1", "wipe2"])
def run(request, ulna7):
    fr = CoulombViscous(ulna7.dof_names, 3.0, 3.0, velocity_scale=0.05)
    res = run_simulation(ulna7, request.param, friction=fr, ideal_filter_gains=(1000.0, 1e4))
    return request.param, fr, res


def test_residual_is_the_ideal_first_order_filter(run, ulna7):
    name, fr, res = run
    log, c = res.log, res.log.contact
    rms_ext = np.sqrt(np.mean(log.tau_ext[c] ** 2, axis=0))
    for K in (1000.0, 1e4):
        r = estimate_residual(ulna7, log, gain=K, friction=fr)
        diff = np.sqrt(np.mean((r - res.ideal_residual[K])[c] ** 2, axis=0))
        carries = rms_ext > 1e-3 * rms_ext.max()
        # below 1 % of the joint's RMS tau_ext in contact, on every joint that carries it ...
        assert np.all(diff[carries] < 0.01 * rms_ext[carries]), (K, diff / rms_ext)
        # ... and joint 7 (tool on its axis: tau_ext = 0) stays at the numerical floor
        assert np.all(diff[~carries] < 0.01 * rms_ext.max())


def test_force_rmse_meets_table_4_2_and_k10000_is_stable(run, ulna7):
    name, fr, res = run
    log = res.log
    rmse = {}
    for K in (1000.0, 1e4):
        r = estimate_residual(ulna7, log, gain=K, friction=fr)
        est = estimate_wrench(ulna7, log.q, r)
        rmse[K] = np.sqrt(np.mean((est.values - log.wrench[:, :3]) ** 2, axis=0))
    assert np.all(rmse[1000.0] <= np.array(TABLE_4_2[name])), rmse[1000.0]
    assert np.all(np.isfinite(rmse[1e4])) and np.all(rmse[1e4] < rmse[1000.0])
    # the thesis' forward Euler diverges at K = 10000, h = 1 ms (K h = 10 > 2)
    with np.errstate(all="ignore"):
        r_euler = estimate_residual(ulna7, log, gain=1e4, friction=fr, method="euler")
    assert not np.all(np.abs(r_euler[-100:]) < 1e3)
