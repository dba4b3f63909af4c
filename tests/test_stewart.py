"""Stewart estimator (paper 003): kinematics, leg model, impedance, contact point, CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

import forceobs
from forceobs.cli import main
from forceobs.demos.stewart import smooth_bump
from forceobs.errors import ConvergenceError, InvalidParameter
from forceobs.sensors.stewart.centre import compliance_centre
from forceobs.sensors.stewart.contact import (
    estimate_shell_contact,
    estimate_shell_contact_free,
    estimate_shell_contact_normal,
    shell_point,
)
from forceobs.sensors.stewart.estimate import estimate_stewart_wrench, simulate_stewart
from forceobs.sensors.stewart.impedance import (
    LegImpedance,
    RationalImpedance,
    identify_impedance,
    impedance_experiment,
)
from forceobs.sensors.stewart.platform import SingularPose, StewartPlatform
from forceobs.sensors.stewart.pneumatic import LegParameters, simulate_legs


@pytest.fixture(scope="module")
def platform() -> StewartPlatform:
    return StewartPlatform("stewart6")


def _poses(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-0.008, 0.008, (n, 3)), rng.uniform(-0.06, 0.06, (n, 3))])


def _rpy(phi: float, theta: float, psi: float) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rx(psi)``, written out here as independent truth."""
    cz, sz, cy, sy, cx, sx = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def test_leg_lengths_match_the_documented_geometry(platform: StewartPlatform, rng) -> None:
    # robots/stewart6/README.md: radii 160 / 110 mm, half angles 6.5 deg, height 110 mm
    base, plate = [], []
    for k in range(3):
        for s in (-1, 1):
            a = np.radians(120 * k + s * 6.5)
            base.append([0.16 * np.cos(a), 0.16 * np.sin(a), 0])
            a = np.radians(120 * k + s * 53.5)
            plate.append([0.11 * np.cos(a), 0.11 * np.sin(a), 0])
    base, plate = np.array(base), np.array(plate)
    for h in _poses(rng, 5):
        p = (_rpy(*h[3:]) @ plate.T).T + h[:3] + [0, 0, 0.11]
        np.testing.assert_allclose(platform.legs(h).length, np.linalg.norm(p - base, axis=1),
                                   atol=1e-12)
    home = platform.inverse_kinematics(np.zeros(6))
    np.testing.assert_allclose(home, 0.0175, atol=1e-12)        # home at mid-stroke


def test_ik_fk_round_trip_over_the_workspace(platform: StewartPlatform, rng) -> None:
    worst = 0.0
    for h in _poses(rng, 40):
        l = platform.inverse_kinematics(h)
        worst = max(worst, np.max(np.abs(platform.forward_kinematics(l) - h)))
    assert worst < 1e-9


def test_leg_jacobian_matches_finite_differences(platform: StewartPlatform, rng) -> None:
    for h in _poses(rng, 5):
        J = platform.leg_jacobian(h)
        eps = 1e-6
        fd = np.column_stack([
            (platform.inverse_kinematics(h + eps * e, check=False)
             - platform.inverse_kinematics(h - eps * e, check=False)) / (2 * eps)
            for e in np.eye(6)])
        np.testing.assert_allclose(J, fd, atol=1e-8)


def test_twist_jacobian_is_the_classical_leg_formula_at_home(platform: StewartPlatform) -> None:
    st = platform.legs(np.zeros(6))
    c = platform.robot.dynamics.frame_placement(np.zeros(6), "shell").translation
    classical = np.hstack([st.unit, np.cross(st.plate - c, st.unit)])
    np.testing.assert_allclose(platform.twist_jacobian(np.zeros(6), "shell"), classical, atol=1e-12)


def test_pose_from_one_pass_matches_the_classical_formulas(platform: StewartPlatform,
                                                           rng) -> None:
    """``platform.at(h)``: the twist Jacobian is ``[u_i, (p_i - c) x u_i]`` at any pose, the leg
    Jacobian the finite differences of the leg lengths, the rest as the separate calls."""
    for h in _poses(rng, 4):
        pose = platform.at(h)
        assert pose.frame == "shell"
        ref = platform.robot.dynamics.frame_placement(h, "shell")
        np.testing.assert_allclose(pose.placement.homogeneous, ref.homogeneous, atol=1e-12)
        c = ref.translation
        st = pose.legs
        np.testing.assert_allclose(st.length, platform.legs(h).length, atol=1e-14)
        classical = np.hstack([st.unit, np.cross(st.plate - c, st.unit)])
        np.testing.assert_allclose(pose.twist_jacobian, classical, atol=1e-12)
        eps = 1e-6
        fd = np.column_stack([
            (platform.inverse_kinematics(h + eps * e, check=False)
             - platform.inverse_kinematics(h - eps * e, check=False)) / (2 * eps)
            for e in np.eye(6)])
        np.testing.assert_allclose(pose.leg_jacobian, fd, atol=1e-8)
        assert pose.measure == pytest.approx(platform.singularity_measure(h), rel=1e-12)
        plate = platform.at(h, "platform")
        np.testing.assert_allclose(plate.twist_jacobian, platform.twist_jacobian(h, "platform"),
                                   atol=1e-12)


def test_compliance_centre_diagonalises_jtj(platform: StewartPlatform) -> None:
    cc = compliance_centre(platform)
    assert cc.off_diagonal < 0.01
    # the shipped shell frame sits at it; diagonal close to eq. (15) of the paper
    shell = platform.robot.dynamics.frame_placement(np.zeros(6), "shell").translation
    np.testing.assert_allclose(cc.position, shell, atol=1e-6)
    np.testing.assert_allclose(cc.diagonal_h_order, [1.6, 1.6, 2.9, 3.7e-2, 1.7e-2, 1.7e-2],
                               rtol=0.05)


def test_bad_poses_and_legs_raise_clear_errors(platform: StewartPlatform) -> None:
    with pytest.raises(InvalidParameter, match="beyond the stroke"):
        platform.inverse_kinematics(np.array([0, 0, 0.03, 0, 0, 0]))
    with pytest.raises(InvalidParameter, match="beyond the stroke"):
        platform.forward_kinematics(np.full(6, 0.04))
    with pytest.raises(InvalidParameter):
        platform.forward_kinematics(np.full(5, 0.01))
    with pytest.raises(ConvergenceError):
        platform.forward_kinematics(np.array([0, 0.035, 0, 0.035, 0, 0.035]), max_iter=1)
    with pytest.raises(SingularPose, match="singular"):       # home itself fails the strict tol
        StewartPlatform(platform.robot, singular_tol=0.99)
    strict = StewartPlatform(platform.robot, singular_tol=0.6)
    with pytest.raises(SingularPose, match="move the plate back"):
        strict.leg_forces_from_wrench(np.array([0, 0, 0, 0, 0.3, 0]), np.ones(6))


def test_contact_point_from_a_known_force(rng) -> None:
    r = 0.15
    R = shell_point(np.radians(120), np.radians(42), r)
    for g in (20, 40, 60):
        g = np.radians(g)
        f = -15 * np.array([np.cos(g) * np.cos(np.radians(120)),
                            np.cos(g) * np.sin(np.radians(120)), np.sin(g)])
        cp = estimate_shell_contact(np.hstack([f, np.cross(R, f)]), r)
        assert abs(cp.alpha_deg - 120) < 1e-6 and abs(cp.beta_deg - 42) < 1e-6
    n = R / r
    cp = estimate_shell_contact_normal(np.hstack([-10 * n, 0, 0, 0]), r)
    assert abs(cp.alpha_deg - 120) < 1e-9 and abs(cp.beta_deg - 42) < 1e-9
    with pytest.raises(InvalidParameter, match="no contact point"):
        estimate_shell_contact(np.zeros(6), r)
    with pytest.raises(InvalidParameter):
        estimate_shell_contact_normal(np.array([0.1, 0, 0, 0, 0, 0]), r)


def test_free_radius_least_squares_and_ill_posed_cases() -> None:
    P = shell_point(np.radians(-30), np.radians(25), 0.12)
    dirs = [np.array([-1.0, 0.3, -0.4]), np.array([-0.5, 0.6, -0.9]), np.array([-0.8, -0.2, -1.0])]
    W = np.array([np.hstack([d, np.cross(P, d)]) * 10 for d in dirs])
    cp = estimate_shell_contact_free(W, radius_bounds=(0.0, 0.3))
    assert cp.well_posed
    np.testing.assert_allclose(cp.point, P, atol=1e-6)
    one = estimate_shell_contact_free(W[0], radius_bounds=(0.0, 0.3))
    assert not one.well_posed
    centre = np.array([np.hstack([d, 0, 0, 0]) * 10 for d in dirs])   # forces through the centre
    assert not estimate_shell_contact_free(centre, radius_bounds=(0.0, 0.3)).well_posed


def test_impedance_force_and_identification_on_synthetic_data(rng) -> None:
    dt = 0.0025
    t = np.arange(2000) * dt
    e = 1e-3 * t                                        # ramp: f = K (T1 e + e t / 2)
    f = LegImpedance(5e4, 0.2).force(e, dt)
    np.testing.assert_allclose(f, 5e4 * (0.2 * e + 1e-3 * t ** 2 / 2), rtol=1e-9, atol=1e-12)
    # displacement of a K (1 + T1 s)/s leg under a random force: X = s F / (K (1 + T1 s))
    K, T1 = 6.0e4, 0.13
    force = signal.lfilter(*signal.butter(2, 3 * 2 * dt), rng.standard_normal(2 ** 17)) * 10
    num, den, _ = signal.cont2discrete(([1.0, 0.0], [K * T1, K]), dt, method="bilinear")
    x = signal.lfilter(np.ravel(num), den, force)
    fit = identify_impedance(force, x, dt)
    assert abs(fit.impedance.K / K - 1) < 0.02 and abs(fit.impedance.T1 / T1 - 1) < 0.02
    with pytest.raises(InvalidParameter):
        LegImpedance(-1.0, 0.1)


def test_second_order_impedance_fit_on_synthetic_data(rng) -> None:
    dt = 0.0025
    true = RationalImpedance(c2=500.0, c1=13000.0, c0=6.0e4, a1=0.02)
    force = signal.lfilter(*signal.butter(2, 3 * 2 * dt), rng.standard_normal(2 ** 17)) * 10
    # X = F s (1 + a1 s) / (c2 s^2 + c1 s + c0), the inverse of the model, by Tustin
    num, den, _ = signal.cont2discrete(([true.a1, 1.0, 0.0], [true.c2, true.c1, true.c0]), dt,
                                       method="bilinear")
    x = signal.lfilter(np.ravel(num), den, force)
    fit = identify_impedance(force, x, dt, order=2).impedance
    band = np.linspace(0.05, 2.0, 50)
    assert np.max(np.abs(fit.response(band) / true.response(band) - 1)) < 0.01
    assert abs(fit.K / true.K - 1) < 0.01
    # its force filter inverts the same model: a ramp error gives c0 t^2/2 + (c1 - a1 c0) t + ...
    e = np.arange(4000) * dt * 1e-3
    f = fit.force(e, dt)
    assert abs(f[-1] / (true.c0 * 1e-3 * (e[-1] / 1e-3) ** 2 / 2) - 1) < 0.05
    with pytest.raises(InvalidParameter):
        identify_impedance(force, x, dt, order=3)


def test_position_control_follows_the_target_response() -> None:
    p = LegParameters()
    t = np.arange(1200) * p.dt
    l, _ = simulate_legs(np.full((len(t), 1), 1e-3), np.zeros((len(t), 1)), p)
    w = p.omega_n
    target = 1e-3 * (1 - (1 + w * t) * np.exp(-w * t))  # eq. (4) step, zeta = 1
    assert np.max(np.abs(l[:, 0] - target)) < 0.05e-3
    # a constant load is rejected in the end (integral action of the observers)
    f = np.zeros((len(t), 1))
    f[100:] = 10.0
    l, _ = simulate_legs(np.zeros((len(t), 1)), f, p)
    assert np.max(np.abs(l)) > 1e-4 and abs(l[-1, 0]) < 1e-7


def test_normal_push_gives_magnitude_and_contact_point(platform: StewartPlatform) -> None:
    dt = 0.0025
    t = np.arange(int(3.5 / dt)) * dt
    r, a, b = 0.15, np.radians(120), np.radians(42)
    n = shell_point(a, b, 1.0)
    mag = 20 * smooth_bump(t, 0.5, 0.5, 2.0)
    W = np.column_stack([-mag[:, None] * n, np.zeros((len(t), 3))])   # through the centre
    run = simulate_stewart(platform, t, W)
    est = estimate_stewart_wrench(platform, run.t, run.l, run.l_ref)          # eq. (17) defaults
    settled = (t > 1.0 + 4 * 0.13) & (mag > 19.99)
    assert np.max(np.abs(est.magnitude[settled] / mag[settled] - 1)) < 0.02
    k = int(np.argmax(mag))
    cp = estimate_shell_contact_normal(est.wrench[k], r)
    assert abs(cp.alpha_deg - 120) < 1 and abs(cp.beta_deg - 42) < 1
    # a push at 20 deg elevation, same point: beta from eq. (12)-(14) with r fixed
    g = np.radians(20)
    u = -np.array([np.cos(g) * np.cos(a), np.cos(g) * np.sin(a), np.sin(g)])
    W2 = np.column_stack([mag[:, None] * u, np.cross(r * n, mag[:, None] * u)])
    run2 = simulate_stewart(platform, t, W2)
    est2 = estimate_stewart_wrench(platform, t, run2.l, run.l_ref)
    cp2 = estimate_shell_contact(est2.wrench[k], r)
    assert abs(cp2.alpha_deg - 120) < 1 and abs(cp2.beta_deg - 42) < 1
    # eq. (10): dropping the off-diagonal of J^T J at the compliance centre costs little but not 0
    dia = estimate_stewart_wrench(platform, t, run2.l, run.l_ref, method="diagonal")
    assert np.max(np.abs(dia.magnitude[settled] / mag[settled] - 1)) < 0.02
    cpd = estimate_shell_contact(dia.wrench[k], r)
    assert abs(cpd.alpha_deg - 120) < 0.5 and abs(cpd.beta_deg - 42) < 0.5
    assert not np.allclose(dia.wrench[k], est2.wrench[k], rtol=1e-6, atol=1e-9)
    # the leg model identified on the simulated leg (fig. 7, eq. (7) shape): whole push within 2 %
    _, f_id, x_id = impedance_experiment(duration=170.0)
    model = identify_impedance(f_id, x_id, dt, order=2).impedance
    est3 = estimate_stewart_wrench(platform, run.t, run.l, run.l_ref, impedance=model)
    push = mag > 10
    assert np.max(np.abs(est3.magnitude[push] / mag[push] - 1)) < 0.02
    with pytest.raises(InvalidParameter, match="method"):
        estimate_stewart_wrench(platform, run.t, run.l, run.l_ref, method="nope")


@pytest.mark.slow
def test_registry_and_cli(tmp_path) -> None:
    assert "stewart6" in forceobs.available_robots()
    out = tmp_path / "demo"
    assert main(["stewart", "demo", "--out", str(out), "--impedance", "eq17", "--no-plots"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert abs(s["fig8_normal"]["beta_deg_eq16"] - 42) < 1
    assert all(abs(r["beta_deg"] - 42) < 1 for r in s["fig9_arbitrary"])
    assert s["free_radius"]["well_posed"] and not s["free_radius_single_wrench"]["well_posed"]
    bad = subprocess.run([sys.executable, "-m", "forceobs", "stewart", "demo", "--force", "0",
                          "--out", str(tmp_path / "bad")], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    assert not (tmp_path / "bad").exists()
    assert main(["stewart", "demo", "--alpha-deg", "nan", "--out", str(tmp_path / "bad")]) == 2
    assert main(["stewart", "demo", "--seed", "-1", "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()


def _follow_eq4(l0: np.ndarray, l_ref: np.ndarray, dt: float, w: float = 8.0) -> np.ndarray:
    """Legs that follow eq. (4) exactly for a reference held over each sample: the continuous
    ODE ``x'' + 2 w x' + w^2 x = w^2 r`` integrated by RK4, 20 substeps a sample."""
    x, v = np.zeros(l0.shape), np.zeros(l0.shape)
    out = np.empty_like(l_ref)

    def f(x, v, r):
        return v, w * w * (r - x) - 2 * w * v
    h = dt / 20
    for k in range(len(l_ref)):
        out[k] = l0 + x
        r = l_ref[k] - l0
        for _ in range(20):
            a1 = f(x, v, r)
            a2 = f(x + h / 2 * a1[0], v + h / 2 * a1[1], r)
            a3 = f(x + h / 2 * a2[0], v + h / 2 * a2[1], r)
            a4 = f(x + h * a3[0], v + h * a3[1], r)
            x = x + h / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0])
            v = v + h / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
    return out


def test_moving_reference_makes_no_ghost_force_with_a_held_reference(platform) -> None:
    dt = 0.0025
    t = np.arange(1600) * dt
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip(t / 2.0, 0, 1))
    l0 = platform.inverse_kinematics(np.zeros(6))
    l_ref = l0 + ramp[:, None] * 0.007                      # every leg 7 mm up over 2 s
    legs = _follow_eq4(l0, l_ref, dt)                       # no load at all
    zoh = estimate_stewart_wrench(platform, t, legs, l_ref)            # default: held
    assert np.max(zoh.magnitude) < 1e-6
    # the reference moves from the first sample: only that sample is the zero (the lag of a
    # longer stretch would be taken as the zero)
    tustin = estimate_stewart_wrench(platform, t, legs, l_ref, hold="tustin", zero_time=0.0)
    # the half-sample lag integrated by K / s: K dt / 2 per metre on each leg (7 mm -> 0.525 N)
    # (the Tustin target runs half a sample ahead of the legs: they seem pushed in)
    np.testing.assert_allclose(tustin.leg_force[-1], -6.0e4 * dt / 2 * 0.007, rtol=0.01)
    assert tustin.magnitude[-1] > 2.0
    with pytest.raises(InvalidParameter, match="hold"):
        estimate_stewart_wrench(platform, t, legs, l_ref, hold="foh")


def _vertical_legs_urdf(tmp_path) -> str:
    """stewart6 with every plate point straight above its base point: all legs parallel."""
    import re
    from pathlib import Path

    text = (Path(forceobs.__file__).parents[2] / "robots/stewart6/stewart6.urdf").read_text()
    base = dict(re.findall(r'<joint name="base_(\w)_joint".*?xyz="([^"]+)"', text, re.S))
    for leg, xyz in base.items():
        text = re.sub(rf'(<joint name="plate_{leg}_joint".*?xyz=")[^"]+', rf"\g<1>{xyz}", text,
                      flags=re.S)
    path = tmp_path / "vertical.urdf"
    path.write_text(text)
    return str(path)


def test_singular_user_platform_and_bad_inputs_are_refused(platform, tmp_path) -> None:
    with pytest.raises(SingularPose, match="home pose h = 0 itself") as exc:
        StewartPlatform(_vertical_legs_urdf(tmp_path))
    assert "move the plate back" not in str(exc.value) and "\n" not in str(exc.value)
    t = np.arange(4) * 0.0025
    l = np.tile(platform.inverse_kinematics(np.zeros(6)), (4, 1))
    with pytest.raises(InvalidParameter, match="l_ref"):
        estimate_stewart_wrench(platform, t, l, np.zeros(5))
    nan = np.array([np.nan, 1.23456789e-3, 2.0, 3.0, 4.0, 5.0])
    for call in (lambda: estimate_shell_contact(nan, 0.15),
                 lambda: platform.leg_forces_from_wrench(np.zeros(6), nan)):
        with pytest.raises(InvalidParameter) as exc:
            call()
        assert "\n" not in str(exc.value) and "nan" in str(exc.value)


def test_shell_contact_validity_from_the_residual_and_pulls() -> None:
    import warnings

    from forceobs.sensors.stewart.contact import PullWarning

    r = 0.15
    p = shell_point(np.radians(120), np.radians(42), r)
    n = p / r
    f = -20 * n + 5 * np.cross(n, [0, 0, 1])
    push = estimate_shell_contact(np.r_[f, np.cross(p, f)], r)
    assert push.well_posed and not push.pull and abs(push.beta_deg - 42) < 1e-6
    # a line of action 0.3 m from the centre misses the 0.15 m shell: 3 N m cannot be explained
    f = np.array([0.0, 0.0, -20.0])
    miss = estimate_shell_contact(np.r_[f, np.cross([0.3, 0.0, 0.0], f)], r)
    assert miss.residual > 1.0 and not miss.well_posed
    # a pull on the dome: without the dome's extent it reads as a push low on the far side
    f = 20 * n + 5 * np.cross(n, [0, 0, 1])
    w = np.r_[f, np.cross(p, f)]
    assert estimate_shell_contact(w, r).beta_deg < 0
    with pytest.warns(PullWarning):
        pull = estimate_shell_contact(w, r, min_beta=0.0)
    assert pull.pull and not pull.well_posed and abs(pull.beta_deg - 42) < 1e-6
    # three outward pulls at one point 10 mm from the centre: not well posed, warned
    p2 = shell_point(0.3, 0.2, 0.01)
    pulls = []
    for g in np.radians([20, 40, 60]):
        f = 10 * np.array([np.cos(g), 0.3, np.sin(g)])
        pulls.append(np.r_[f, np.cross(p2, f)])
    with pytest.warns(PullWarning):
        c = estimate_shell_contact_free(np.array(pulls), radius_bounds=(0.0, 0.3))
    assert c.pull and not c.well_posed
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = estimate_shell_contact_free(-np.array(pulls), radius_bounds=(0.0, 0.3))
    assert c.well_posed and abs(c.radius - 0.01) < 1e-6


def test_streaming_leg_forces_by_hand(platform) -> None:
    """The leg forces of one update after another, worked out here: eq. (17) is
    ``K (T1 e + int e dt)`` with the trapezoidal integral, each sample of the unloaded stretch using
    the mean error so far as its zero (``f_k = F(e - m_k)`` at k), the stretch's mean after it; the
    rational model's response to a step of the leg error is ``A + c0 t + (C / a1) e^(-t / a1)``
    with ``A = c1 - c0 a1``, ``C = c2 - a1 A`` (partial fractions, continuous time)."""
    from forceobs.sensors.stewart.estimate import StewartStream

    dt, n0, n = 0.0025, 8, 60
    K, T1 = 6.0e4, 0.13
    l0 = platform.inverse_kinematics(np.zeros(6))
    rng = np.random.default_rng(4)
    e = np.zeros((n, 6))
    e[:n0] = 2e-4 + rng.normal(0, 1e-5, (n0, 6))        # an offset and noise: the zero
    e[n0:] = 2e-4 + np.array([3e-4, -1e-4, 0.0, 2e-4, 0.0, -2e-4])
    stream = StewartStream(platform, dt, impedance=LegImpedance(K, T1), zero_time=n0 * dt)
    f = np.array([stream.update(l0 + e[k], l0).leg_force for k in range(n)])
    want = np.empty((n, 6))
    for k in range(n):
        zero = e[:min(k, n0 - 1) + 1].mean(axis=0)
        x = e[:k + 1] - zero
        want[k] = K * (T1 * x[-1] + dt * (x.sum(axis=0) - (x[0] + x[-1]) / 2))
    np.testing.assert_allclose(f, want, rtol=1e-9, atol=1e-6)
    # the rational model: a 0.2 mm step on leg a after the stretch
    c2, c1, c0, a1 = 2.0e3, 1.0e4, 6.0e4, 0.05
    stream = StewartStream(platform, dt, impedance=RationalImpedance(c2, c1, c0, a1),
                           zero_time=n0 * dt)
    step = np.zeros(6)
    step[0] = 2e-4
    f = np.array([stream.update(l0 + (step if k >= n0 else 0.0), l0).leg_force
                  for k in range(n0 + 400)])
    # Tustin's trapezoid sees the sampled step half a sample early
    t = (np.arange(n0 + 400) - n0 + 0.5) * dt
    A, C = c1 - c0 * a1, c2 - a1 * (c1 - c0 * a1)
    cont = 2e-4 * (A + c0 * t + C / a1 * np.exp(-t / a1))
    late = t > 4 * a1                      # and differs by O(dt^2) while the exponential lasts
    np.testing.assert_allclose(f[late, 0], cont[late], rtol=1e-4)
    np.testing.assert_allclose(f[:, 1:], 0.0, atol=1e-9)
    np.testing.assert_allclose(f[:n0, 0], 0.0, atol=1e-9)


def test_streaming_wrench_against_the_push_and_in_plate_axes(platform) -> None:
    dt = 0.0025
    t = np.arange(int(1.5 / dt)) * dt
    a, b = np.radians(120), np.radians(42)
    n = shell_point(a, b, 1.0)
    mag = 20 * smooth_bump(t, 0.3, 0.3, 0.8)
    W = np.column_stack([-mag[:, None] * n, np.zeros((len(t), 3))])
    run = simulate_stewart(platform, t, W, h_ref=np.array([0.002, -0.001, 0.003, 0.05, 0.03,
                                                           -0.04]))
    from forceobs.sensors.stewart.estimate import StewartStream

    stream = StewartStream(platform, dt)
    S = [stream.update(run.l[k], run.l_ref[k]) for k in range(len(t))]
    settled = (t > 0.6 + 4 * 0.13) & (mag > 19.99)
    assert settled.sum() > 50
    got = np.array([s.wrench for s in S])
    # eq. (17) with the paper's K, T1 on the simulated legs: within 2 % once settled (the
    # identified model is exact, test_the_unloaded_zero...), pointing along the push
    np.testing.assert_allclose(got[settled, :3], W[settled, :3], atol=0.02 * 20)
    # plate axes: the tilted plate's own rotation, written out here (Rz Ry Rx of h)
    k = int(np.argmax(mag))
    Rk = _rpy(*S[k].h[3:])
    np.testing.assert_allclose(S[k].wrench_local[:3], Rk.T @ S[k].wrench[:3], atol=1e-9)
    np.testing.assert_allclose(S[k].h, run.h[k], atol=1e-9)


def test_cli_estimate_on_a_user_log(platform, tmp_path) -> None:
    dt = 0.0025
    t = np.arange(1000) * dt
    n = shell_point(np.radians(120), np.radians(42), 1.0)
    mag = 20 * smooth_bump(t, 0.3, 0.3, 1.2)
    W = np.column_stack([-mag[:, None] * n, np.zeros((len(t), 3))])
    run = simulate_stewart(platform, t, W)
    log = tmp_path / "legs.npz"
    np.savez(log, t=t, l=run.l, l_ref=run.l_ref)
    out = tmp_path / "est.npz"
    assert main(["stewart", "estimate", str(log), "--robot", "stewart6", "--radius", "0.15",
                 "--out", str(out)]) == 0
    with np.load(out) as z:
        k = int(np.flatnonzero(mag > 19.99)[-1])            # end of the hold: settled
        assert abs(np.linalg.norm(z["wrench"][k, :3]) / mag[k] - 1) < 0.03
        p = z["contact_point"][k]
        assert z["contact_valid"][k] and np.linalg.norm(p - 0.15 * n) < 0.005
        np.testing.assert_allclose(z["contact_point_plate"][k], p, atol=1e-9)   # plate at home
        assert json.loads(str(z["settings"]))["frame"] == "shell"
    for argv in (["stewart", "estimate", str(tmp_path / "none.npz"), "--out", str(out)],
                 ["stewart", "estimate", str(log), "--robot", _vertical_legs_urdf(tmp_path),
                  "--out", str(tmp_path / "v.npz")],
                 ["stewart", "estimate", str(log), "--K", "-1", "--out", str(tmp_path / "v.npz")],
                 ["stewart", "estimate", str(log), "--zero-time", "-1", "--out",
                  str(tmp_path / "v.npz")],
                 ["stewart", "estimate", str(log), "--zero-time", "3", "--out",
                  str(tmp_path / "v.npz")],
                 ["stewart", "demo", "--beta-deg", "120", "--out", str(tmp_path / "d")],
                 ["stewart", "demo", "--radius", "0", "--out", str(tmp_path / "d")]):
        assert main(argv) == 2
    assert not (tmp_path / "v.npz").exists() and not (tmp_path / "d").exists()


def test_a_singular_measured_pose_stops_both_methods(platform) -> None:
    strict = StewartPlatform(platform.robot, singular_tol=0.6)     # home 0.665, this pose 0.57
    h = np.array([0, 0, -0.012, 0, 0.15, 0])
    l = np.tile(platform.inverse_kinematics(h), (3, 1))
    t = np.arange(3) * 0.0025
    for method in ("full", "diagonal"):
        with pytest.raises(SingularPose, match="move the plate back"):
            estimate_stewart_wrench(strict, t, l, l[0], method=method, zero_time=0.0)


def test_cli_estimate_object_array_is_one_line(tmp_path, capsys):
    from forceobs.cli import main as cli_main

    np.savez(tmp_path / "obj.npz", t=np.arange(3.0), l=np.array([[1.0] * 6, [1.0]], dtype=object),
             l_ref=np.zeros(6))
    rc = cli_main(["stewart", "estimate", str(tmp_path / "obj.npz"), "--robot", "stewart6",
                   "--out", str(tmp_path / "e.npz")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "column 'l'" in err and "dtype object" in err
    assert not (tmp_path / "e.npz").exists()


@pytest.mark.parametrize(("start", "rise", "length", "offset", "zero_time"), [
    (0.5, 0.5, 3.5, 0.002, None),     # l_ref shifted by 2 mm: a constant calibration offset
    (0.0, 0.3, 2.5, 0.0, 0.0),        # a push rising from the log's first sample
])
def test_the_unloaded_zero(
        platform: StewartPlatform, start: float, rise: float, length: float,
        offset: float, zero_time: float | None) -> None:
    """A 20 N normal push reads 20 N once settled. An offset of l_ref is no force (the integral
    of eq. (17) turned 2 mm into 3.5 kN within 7 s); a push from t = 0 is measured with
    ``zero_time=0`` (a mean over the first 5 samples as the zero read 30.5 N)."""
    dt = 0.0025
    t = np.arange(int(length / dt)) * dt
    n = shell_point(np.radians(120), np.radians(42), 1.0)
    mag = 20 * smooth_bump(t, start, rise, 2.0)
    W = np.column_stack([-mag[:, None] * n, np.zeros((len(t), 3))])
    run = simulate_stewart(platform, t, W)
    zero = {} if zero_time is None else {"zero_time": zero_time}
    est = estimate_stewart_wrench(platform, run.t, run.l, run.l_ref + offset, **zero)
    settled = (t > start + rise + 4 * 0.13) & (mag > 19.99)
    assert settled.sum() > 100
    assert np.max(np.abs(est.magnitude[settled] / mag[settled] - 1)) < 0.02


def test_noisy_potentiometers_on_an_independent_platform(tmp_path) -> None:
    """The paper's potentiometers (6.1 um rms noise, 12.2 um steps) on a platform, legs and
    sensors written in tests/stewart_truth.py: 5 N pushes keep a contact-angle error of a degree
    or two (measured: median 1.10 deg, p95 2.49 deg; noise-free max 0.0024 deg), where one noisy
    sample as the zero read 14.1 deg median, 37.9 deg p95 (a mean of 5 samples: 5.2, 8.3 deg)."""
    import stewart_truth as truth


    path = tmp_path / "truth.urdf"
    path.write_text(truth.urdf())
    plat = StewartPlatform(str(path), stroke=truth.STROKE)
    imp = LegImpedance(truth.K, truth.T1)
    dt = 0.0025
    t = np.arange(int(round(1.2 / dt))) * dt
    shape = smooth_bump(t, 0.4, 0.2, 1.0)
    hold = np.flatnonzero(shape > 0.999)[::4]
    rng = np.random.default_rng(23)
    ang = {"noisy": [], "noise-free": []}
    for a, b in ((0.3, 0.4), (2.2, 0.9), (4.0, 0.25), (5.5, 1.1)):
        normal = np.array([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)])
        F = -5.0 * shape[:, None] * normal
        for kind, gen in (("noisy", rng), ("noise-free", None)):
            l, l0 = truth.push_run(t, F, a, b, gen)
            est = estimate_stewart_wrench(plat, t, l, l0, impedance=imp)
            for k in hold:
                cp = estimate_shell_contact(est.wrench_local[k], truth.RADIUS)
                ang[kind].append(float(truth.shell_angle_deg(
                    np.radians(cp.alpha_deg), np.radians(cp.beta_deg), a, b)))
    assert np.max(ang["noise-free"]) < 0.05
    assert np.median(ang["noisy"]) < 3.0 and np.percentile(ang["noisy"], 95) < 6.0
