"""The simulator: energy bookkeeping, contact ground truth, stick/slip friction, noise, errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize

from forceobs.errors import InvalidParameter
from forceobs.sim import Noise, run_simulation, simulate, simulate_reference
from forceobs.sim.integrate import _box_friction


def sinusoid(robot, T=0.4, dt=1e-3, amp=0.4, w=6.0):
    t = np.arange(0, T + 1e-12, dt)
    q0 = np.array([0.1, 0.8, 0.2, 1.4, -0.2, 0.6, 0.1])[: robot.nq]
    phase = np.arange(robot.nv)
    q = q0 + amp * np.sin(w * t[:, None] + phase)
    v = amp * w * np.cos(w * t[:, None] + phase)
    a = -amp * w * w * np.sin(w * t[:, None] + phase)
    return t, q, v, a


def energy(robot, q, v):
    m, d = robot.model, robot.model.createData()
    return np.array([pin.computeKineticEnergy(m, d, qi, vi) + pin.computePotentialEnergy(m, d, qi)
                     for qi, vi in zip(q, v, strict=True)])


def test_free_motion_energy_bookkeeping(ulna7):
    # log at the plant step: the work of the held torque is exact, friction from the samples
    t, q, v, a = sinusoid(ulna7, dt=1e-4)
    log = simulate_reference(ulna7, t, q, v, a, dt=1e-4, friction="robot")
    assert np.all(log.tau_ext == 0) and not log.contact.any()
    E = energy(ulna7, log.q, log.v)
    dq = np.diff(log.q, axis=0)
    w_ctrl = np.sum(log.tau[:-1] * dq)
    fr = ulna7.friction
    w_fric = -np.sum(fr.torque(log.v[:-1]) * dq)
    assert abs(w_ctrl) > 1.0 and w_fric < -1.0
    # kinetic + potential change = work of control and friction, within integrator error
    assert E[-1] - E[0] == pytest.approx(w_ctrl + w_fric, abs=5e-4 * (abs(w_ctrl) + abs(w_fric)))


def test_rk4_is_more_accurate_than_euler(ulna7):
    t, q, v, a = sinusoid(ulna7, T=0.2)
    fine = simulate_reference(ulna7, t, q, v, a, dt=1e-5, friction=None)
    e_err = simulate_reference(ulna7, t, q, v, a, dt=1e-3, friction=None).q - fine.q
    r_err = simulate_reference(ulna7, t, q, v, a, dt=1e-3, friction=None,
                               integrator="rk4").q - fine.q
    assert np.abs(r_err).max() < 0.2 * np.abs(e_err).max()


def test_box_friction_matches_a_bounded_qp():
    rng = np.random.default_rng(3)
    for _ in range(5):
        B = rng.normal(size=(5, 5))
        A = 1e-3 * (B @ B.T + 5 * np.eye(5))
        v_free = rng.normal(scale=0.01, size=5)
        fmax = rng.uniform(0.5, 4.0, size=5)
        f = _box_friction(A, v_free, fmax, np.ones(5, bool), np.sign(v_free))
        ref = minimize(lambda x, A=A, b=v_free: 0.5 * x @ A @ x - x @ b, np.zeros(5),
                       jac=lambda x, A=A, b=v_free: A @ x - b,
                       bounds=list(zip(-fmax, fmax, strict=True)),
                       method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12})
        np.testing.assert_allclose(f, ref.x, atol=1e-6)
        v_new = v_free - A @ f
        inside = np.abs(f) < fmax - 1e-9
        np.testing.assert_allclose(v_new[inside], 0, atol=1e-12)          # sticking joints
        assert np.all(v_new[~inside] * f[~inside] >= -1e-12)              # sliding: opposes


@pytest.fixture(scope="module")
def wipe(ulna7):
    return run_simulation(ulna7, "wipe1")


def test_log_layout_and_settings(wipe, ulna7):
    log = wipe.log
    assert len(log) == 5001 and log.t[1] == pytest.approx(1e-3)
    s = log.settings
    for key in ("robot", "trajectory", "friction", "dt", "control_dt", "force", "table"):
        assert key in s
    assert s["robot"] == "ulna7" and s["dt"] == 1e-4 and s["control_dt"] == pytest.approx(1e-3)
    assert s["friction"]["joints"]["joint1"] == {"Fc": 3.0, "Fv": 3.0, "F0": 0.0}
    R = np.array(s["table"]["rotation"])
    assert R.shape == (3, 3) and len(s["table"]["origin"]) == 3
    assert log.frame == "tool" and set(np.unique(log.phase)) == {1, 2, 3, 4, 5}


def test_normal_force_within_5_percent_while_wiping(wipe, ulna7):
    log = wipe.log
    n = np.array(log.settings["table"]["rotation"])[:, 2]
    fn = log.wrench[:, :3] @ n
    wiping = log.phase == 3
    assert np.all(np.abs(fn[wiping] - 10.0) < 0.5)
    # free air in the approach and retreat phases (a touch of a few mN in the last
    # milliseconds of the approach is tracking error of 1e-5 m, not contact)
    free = (log.phase == 1) | (log.phase == 5)
    assert np.abs(log.wrench[free, :3]).max() < 0.01
    assert np.all(log.tau_ext[~log.contact] == 0)


def test_tau_ext_is_jacobian_transpose_of_the_wrench(wipe, ulna7):
    log = wipe.log
    J = ulna7.dynamics.frame_jacobian_batch(log.q[::50], "tool")
    np.testing.assert_allclose(np.einsum("nji,nj->ni", J, log.wrench[::50]), log.tau_ext[::50],
                               atol=1e-10)


def test_surface_friction_opposes_sliding(wipe, ulna7):
    log = wipe.log
    R = np.array(log.settings["table"]["rotation"])
    n = R[:, 2]
    vel = ulna7.dynamics.frame_velocity_batch(log.q, log.v, "tool")[:, :3]
    vt = vel - np.outer(vel @ n, n)
    f = log.wrench[:, :3]
    ft = f - np.outer(f @ n, n)
    sliding = log.contact & (np.linalg.norm(vt, axis=1) > 0.02)
    assert sliding.sum() > 1000
    cos = np.sum(ft[sliding] * vt[sliding], axis=1) / (
        np.linalg.norm(ft[sliding], axis=1) * np.linalg.norm(vt[sliding], axis=1))
    assert np.all(cos < -0.999)
    # magnitude, eq. 3.2 (slip corrected): mu_s F_n |v_t| / sqrt(|v_t|^2 + v_s^2) + mu_k |v_t|
    fn = f[sliding] @ n
    speed = np.linalg.norm(vt[sliding], axis=1)
    vs = log.settings["table"]["slip_velocity"]
    np.testing.assert_allclose(np.linalg.norm(ft[sliding], axis=1),
                               0.4 * fn * speed / np.hypot(speed, vs) + 0.3 * speed, rtol=1e-9)


def test_noise_is_seeded_and_leaves_ground_truth(ulna7):
    t, q, v, a = sinusoid(ulna7, T=0.05)
    noise = Noise(q_std=1e-4, tau_std=0.01, q_step=1e-5)
    a1 = simulate_reference(ulna7, t, q, v, a, noise=noise, seed=4)
    a2 = simulate_reference(ulna7, t, q, v, a, noise=noise, seed=4)
    b = simulate_reference(ulna7, t, q, v, a, noise=noise, seed=5)
    clean = simulate_reference(ulna7, t, q, v, a)
    np.testing.assert_array_equal(a1.q, a2.q)
    assert np.abs(a1.q - b.q).max() > 0
    np.testing.assert_allclose(a1.q / 1e-5, np.round(a1.q / 1e-5), atol=1e-6)
    assert 0.005 < np.std(a1.tau - clean.tau) < 0.02
    np.testing.assert_array_equal(a1.v, clean.v)
    assert a1.settings["noise"]["q_std"] == 1e-4


def test_bad_settings_raise(ulna7):
    with pytest.raises(InvalidParameter, match="whole multiple"):
        simulate(ulna7, "wipe1", dt=3e-4)
    with pytest.raises(InvalidParameter, match="integrator"):
        simulate(ulna7, "wipe1", integrator="midpoint")
    with pytest.raises(InvalidParameter, match="force"):
        simulate(ulna7, "wipe1", force=-1.0)
    with pytest.raises(InvalidParameter, match="friction"):
        simulate(ulna7, "wipe1", friction="no-such-preset")
    with pytest.raises(InvalidParameter, match="noise"):
        simulate(ulna7, "wipe1", noise="q_std=abc")


def test_fast_interval_loop_matches_the_per_step_path(ulna7, wipe):
    # record_friction takes the per-step Plant.euler path, the default run (fixture) the
    # interval loop Plant.euler_interval with its own friction code and skipped contact checks
    slow = run_simulation(ulna7, "wipe1", record_friction=True).log
    np.testing.assert_allclose(wipe.log.q, slow.q, atol=1e-12)
    np.testing.assert_allclose(wipe.log.wrench, slow.wrench, atol=1e-9)
    np.testing.assert_array_equal(wipe.log.contact, slow.contact)
