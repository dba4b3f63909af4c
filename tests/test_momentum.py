"""Momentum residual observer against an independent RK4 simulation and hand-derived filters."""

from __future__ import annotations

import numpy as np
import pytest
import reference_observer as reference
from groundtruth import moving_torque, simulate_rk4

import forceobs
from forceobs.friction.law import CoulombViscous
from forceobs.observers import (
    MomentumObserver,
    estimate_residual,
    estimate_wrench,
    filter_residual,
)

WRENCH = np.array([4.0, -3.0, 6.0, 0.0, 0.0, 0.0])


def _log(sim: dict) -> forceobs.JointLog:
    return forceobs.JointLog(sim["t"], sim["q"], sim["v"], sim["tau"], tau_ext=sim["tau_ext"])


@pytest.fixture(scope="module")
def viscous(ulna7):
    return CoulombViscous(ulna7.dof_names, 0.0, 1.0)


@pytest.fixture(scope="module")
def pushed_run(ulna7, viscous):
    """ulna7 moves under a constant force at the tool and comes to rest; 1 ms control."""
    q0 = ulna7.neutral() + np.array([0.2, 0.5, -0.3, 0.9, 0.2, 0.4, 0.1])
    sim = simulate_rk4(ulna7.model, q0, moving_torque(ulna7.model, settle=True), duration=1.6,
                       control_dt=1e-3, substeps=4, frame_id=ulna7.frame_id("tool"),
                       wrench=WRENCH, friction=viscous.torque)
    return _log(sim)


@pytest.fixture(scope="module")
def free_run(ulna7, viscous):
    q0 = ulna7.neutral() + np.array([0.1, 0.4, 0.2, 0.8, -0.2, 0.3, 0.0])
    sim = simulate_rk4(ulna7.model, q0, moving_torque(ulna7.model, amplitude=0.3), duration=0.6,
                       control_dt=1e-3, substeps=4, friction=viscous.torque)
    return _log(sim)


def test_constant_wrench_is_recovered(ulna7, viscous, pushed_run):
    assert np.ptp(pushed_run.q, axis=0).max() > 0.1  # the arm really moves
    r = estimate_residual(ulna7, pushed_run, gain=1000.0, friction=viscous)
    est = estimate_wrench(ulna7, pushed_run.q, r, "tool")
    late = est.values[-100:]
    rel = np.abs(late - WRENCH[:3]).max() / np.linalg.norm(WRENCH[:3])
    assert rel < 1e-3
    full = estimate_wrench(ulna7, pushed_run.q, r, "tool", components="wrench")
    assert np.abs(full.values[-100:] - WRENCH).max() / np.linalg.norm(WRENCH) < 1e-3
    assert np.all(np.isfinite(est.condition)) and est.condition.min() >= 1.0


def test_residual_tracks_tau_ext_in_joint_space(ulna7, viscous, pushed_run):
    r = estimate_residual(ulna7, pushed_run, gain=1000.0, friction=viscous)
    err = np.abs(r[-100:] - pushed_run.tau_ext[-100:]).max()
    assert err < 1e-3 * np.abs(pushed_run.tau_ext).max()


def test_free_motion_residual_is_tiny(ulna7, viscous, free_run):
    assert np.abs(free_run.v).max() > 0.3
    r = estimate_residual(ulna7, free_run, gain=1000.0, friction=viscous)
    assert np.abs(r).max() < 1e-4


def test_missing_friction_model_shows_up_in_the_residual(ulna7, viscous, free_run):
    """Without compensation the residual is minus the (viscous) friction torque, low-passed."""
    r = estimate_residual(ulna7, free_run, gain=1000.0, friction=None)
    truth = -viscous.torque(free_run.v)
    assert np.abs(r[50:] - truth[50:]).max() < 0.01 * np.abs(truth).max()


def test_linear_hold_on_zoh_torque_leaves_a_ghost_force(ulna7, viscous, free_run):
    zoh = estimate_residual(ulna7, free_run, gain=1000.0, friction=viscous, torque_hold="zoh")
    lin = estimate_residual(ulna7, free_run, gain=1000.0, friction=viscous, torque_hold="linear")
    f_zoh = estimate_wrench(ulna7, free_run.q, zoh).values
    f_lin = estimate_wrench(ulna7, free_run.q, lin).values
    assert np.abs(f_zoh).max() < 1e-3
    assert np.abs(f_lin).max() > 10 * np.abs(f_zoh).max()


def test_log_starting_while_moving_gives_no_kick(ulna7, viscous, free_run):
    part = free_run.slice(300, len(free_run))
    assert np.abs(part.v[0]).max() > 0.05
    r = estimate_residual(ulna7, part, gain=1000.0, friction=viscous)
    assert np.abs(r).max() < 1e-4


def test_variable_sample_time(ulna7, viscous, free_run):
    keep = np.ones(len(free_run), bool)
    keep[1::3] = False  # intervals of 1 and 2 ms
    sub = forceobs.JointLog(free_run.t[keep], free_run.q[keep], free_run.v[keep],
                            free_run.tau[keep])
    # with dropped samples the held torque of the dropped interval is lost: use the exact
    # integral of the held torque by giving each kept sample the mean torque until the next one
    tau = np.empty_like(sub.tau)
    idx = np.flatnonzero(keep)
    for j, (a, b) in enumerate(zip(idx[:-1], idx[1:], strict=True)):
        tau[j] = free_run.tau[a:b].mean(axis=0)
    tau[-1] = free_run.tau[idx[-1]]
    sub = forceobs.JointLog(sub.t, sub.q, sub.v, tau)
    r = estimate_residual(ulna7, sub, gain=1000.0, friction=viscous)
    assert np.abs(r).max() < 5e-4


def test_batch_and_stream_against_the_reference_observer(ulna7, pushed_run):
    """Both paths against the observer written out in tests/reference_observer.py (CRBA and
    the Coriolis matrix a sample, the recursion as a loop), for each method and hold."""
    fr = CoulombViscous(ulna7.dof_names, 3.0, 3.0, velocity_scale=0.01)
    log = pushed_run
    for method in ("exact", "euler"):
        for hold in ("zoh", "linear"):
            ref = reference.residual(ulna7.model, log.t, log.q, log.v, log.tau, 300.0,
                                     fr.torque(log.v), method, hold)
            scale = max(1.0, np.abs(ref).max())
            batch = estimate_residual(ulna7, log, gain=300.0, friction=fr, method=method,
                                      torque_hold=hold)
            obs = MomentumObserver(ulna7, gain=300.0, friction=fr, method=method,
                                   torque_hold=hold)
            stream = np.array([obs.update(*s) for s in
                               zip(log.t, log.q, log.v, log.tau, strict=True)])
            # the stream's terms are exact: rounding only
            assert np.abs(stream - ref).max() <= 1e-12 * scale      # measured 7e-14
            # the batch takes C^T v from a directional derivative of M(q) v (error ~1e-10 of
            # |M| |v|^2): measured 2.2e-9 against |r| 8.3 on every OpenBLAS kernel: 10x margin
            assert np.abs(batch - ref).max() <= 3e-9 * scale


@pytest.mark.parametrize("kh", [0.1, 1.0, 10.0, 100.0])
def test_exact_filter_is_the_first_order_step_response(kh):
    """A step of tau_ext = 2 N m: r_k = 2 (1 - exp(-K t_k)) exactly, for any K h."""
    h, n = 1e-3, 400
    K = kh / h
    dy = np.full((n, 1), 2.0 * h)
    r = filter_residual(dy, np.full(n, h), np.array([K]), "exact")
    t = np.arange(n + 1) * h
    assert np.allclose(r[:, 0], 2.0 * (1.0 - np.exp(-K * t)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kh,diverges", [(0.1, False), (1.0, False), (1.9, False),
                                         (10.0, True), (100.0, True)])
def test_euler_diverges_where_theory_says(kh, diverges):
    """Forward Euler r_k+1 = (1 - K h) r_k + K dy_k is stable iff |1 - K h| < 1."""
    h, n = 1e-3, 200
    dy = np.full((n, 1), 2.0 * h)
    r = filter_residual(dy, np.full(n, h), np.array([kh / h]), "euler")
    if diverges:
        assert np.abs(r[-1, 0]) > 1e6
    else:
        assert abs(r[-1, 0] - 2.0) < 1e-6


@pytest.mark.parametrize("gain", [100.0, 1000.0, 10000.0, 100000.0])
def test_exact_observer_stable_for_large_gain_times_step(ulna7, viscous, pushed_run, gain):
    r = estimate_residual(ulna7, pushed_run, gain=gain, friction=viscous)
    assert np.isfinite(r).all()
    late = slice(-50, None)
    scale = np.abs(pushed_run.tau_ext).max()
    assert np.abs(r[late] - pushed_run.tau_ext[late]).max() < 2e-3 * scale
    if gain >= 10000.0:
        euler = estimate_residual(ulna7, pushed_run, gain=gain, friction=viscous, method="euler")
        assert not np.isfinite(euler).all() or np.abs(euler).max() > 1e6


def test_bad_observer_settings_raise(ulna7, pushed_run):
    with pytest.raises(forceobs.InvalidParameter, match="gain"):
        estimate_residual(ulna7, pushed_run, gain=-1.0)
    with pytest.raises(forceobs.InvalidParameter, match="method"):
        estimate_residual(ulna7, pushed_run, method="rk4")
    with pytest.raises(forceobs.InvalidParameter, match="torque_hold"):
        estimate_residual(ulna7, pushed_run, torque_hold="foh")
    with pytest.raises(forceobs.FrameNotFound, match="tool"):
        estimate_wrench(ulna7, pushed_run.q, np.zeros((len(pushed_run), 7)), "tol")
    obs = MomentumObserver(ulna7)
    obs.update(0.0, pushed_run.q[0], pushed_run.v[0], pushed_run.tau[0])
    with pytest.raises(forceobs.InvalidParameter, match="t="):
        obs.update(0.0, pushed_run.q[1], pushed_run.v[1], pushed_run.tau[1])
    with pytest.raises(forceobs.LogError, match="row"):
        obs.update(1.0, pushed_run.q[1] * np.nan, pushed_run.v[1], pushed_run.tau[1])
    # a bad torque or velocity in a later sample is named in that sample, on both holds
    for hold in ("zoh", "linear"):
        for k, bad in ((1, np.nan), (2, np.inf), (2, -np.inf)):
            obs = MomentumObserver(ulna7, torque_hold=hold)
            for i in range(3):
                obs.update(pushed_run.t[i], pushed_run.q[i], pushed_run.v[i], pushed_run.tau[i])
            sig = [pushed_run.q[3].copy(), pushed_run.v[3].copy(), pushed_run.tau[3].copy()]
            sig[k][4] = bad
            with pytest.raises(forceobs.LogError, match=("v", "tau")[k - 1]):
                obs.update(pushed_run.t[3], *sig)


def _recursion_by_hand(a, x, r0):
    r = np.empty((len(x) + 1, x.shape[1]))
    r[0] = r0
    for k in range(len(x)):
        r[k + 1] = a[k] * r[k] + x[k]
    return r


@pytest.mark.parametrize("method", ["exact", "euler"])
def test_uneven_clock_filter_equals_the_per_sample_recursion(method, rng):
    """Jittered clock (0.7-8.8 ms as on a real Panda, plus a 0.3 s gap): the vectorised filter
    equals the recursion r+ = a r + b dy written out sample by sample."""
    n, K = 3001, np.array([5.0, 50.0, 300.0])
    h = 1e-3 * rng.uniform(0.7, 8.8, n - 1)
    h[1234] = 0.3                                  # a dropout: e^{-K h} underflows to ~0
    if method == "euler":
        h = np.minimum(h, 1.5 / K.max())           # a stable Euler step
    dy = rng.normal(size=(n - 1, 3)) * 1e-3
    r0 = np.array([0.5, -1.0, 2.0])
    if method == "exact":
        a = np.exp(-np.outer(h, K))
        x = (1.0 - a) * dy / h[:, None]
    else:
        a = 1.0 - np.outer(h, K)
        x = K * dy
    ref = _recursion_by_hand(a, x, r0)
    r = filter_residual(dy, h, K, method, r0)
    assert np.abs(r - ref).max() <= 1e-12 * np.abs(ref).max()


def test_chunked_residual_equals_one_pass(ulna7, pushed_run):
    """The chunked batch observer (state carried across chunk seams) equals a single chunk."""
    from forceobs.observers.momentum import iter_residual

    whole = estimate_residual(ulna7, pushed_run, gain=300.0)
    parts = list(iter_residual(ulna7, pushed_run, gain=300.0, chunk=97))
    assert [s for s, _ in parts][:3] == [0, 97, 193]
    chunked = np.concatenate([r for _, r in parts])
    assert chunked.shape == whole.shape
    assert np.abs(chunked - whole).max() <= 1e-12 * np.abs(whole).max()


def test_uneven_clock_batch_and_stream_against_the_reference(ulna7, pushed_run, rng):
    """On a jittered, resampled log the batch and the per-sample observer equal the observer
    written out in tests/reference_observer.py."""
    keep = np.sort(rng.choice(len(pushed_run), size=len(pushed_run) // 2, replace=False))
    log = pushed_run.slice(0, len(pushed_run))
    log = forceobs.JointLog(log.t[keep], log.q[keep], log.v[keep], log.tau[keep])
    per_joint = np.linspace(150.0, 600.0, ulna7.nv)   # a gain vector takes the other path
    p, w = reference.exact_terms(ulna7.model, log.q, log.v)
    for gain, method in ((500.0, "exact"), (per_joint, "exact"), (per_joint, "euler")):
        if method == "euler":                          # K h < 2 on the longest interval
            gain = gain * (1.9 / (gain.max() * np.diff(log.t).max()))
        ref = reference.filter_loop(log.t, p, w, log.tau, gain, method)
        batch = estimate_residual(ulna7, log, gain=gain, friction=None, method=method)
        obs = MomentumObserver(ulna7, gain=gain, friction=None, method=method)
        stream = np.array([obs.update(*s)
                           for s in zip(log.t, log.q, log.v, log.tau, strict=True)])
        assert np.abs(stream - ref).max() <= 1e-12 * np.abs(ref).max()
        # the batch's directional derivative: e^2 of the derivatives along v, ~6e-10 here
        # measured 2.2e-9 against |r| 3.95 (5.6e-10 relative) on every kernel: 10x margin
        assert np.abs(batch - ref).max() <= 6e-9 * np.abs(ref).max()
