"""Detection thresholds and isolation against logs built in the test from the true dynamics.

The true arm differs from the observer's model inside the uncertainty bands; its joint torques
come from Pinocchio's RNEA of the true model plus the true friction minus a known external torque
``J^T f`` (a push of known link, point, window), so every number is checked against a truth that
does not go through the observer or the bounds.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.friction.law import CoulombViscous
from forceobs.io.log import JointLog
from forceobs.observers import estimate_residual
from forceobs.observers.contact import (
    Uncertainty,
    calibrate,
    detect_in_residual,
    isolate,
    thresholds,
)
from forceobs.sensitivity import perturb

GAIN = 50.0


def _motion(robot: forceobs.Robot, T: float, dt: float, seed: int = 3):
    """A smooth multi-sine joint motion around the middle of the joint range."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, T, dt)
    lo, hi = robot.lower_limits, robot.upper_limits
    mid = np.where(np.isfinite(lo + hi), 0.5 * (lo + hi), 0.0)
    amp = rng.uniform(0.2, 0.4, robot.nv)
    w = rng.uniform(1.0, 2.5, robot.nv)
    ph = rng.uniform(0, 2 * np.pi, robot.nv)
    q = mid + amp * np.sin(np.outer(t, w) + ph)
    v = amp * w * np.cos(np.outer(t, w) + ph)
    a = -amp * w ** 2 * np.sin(np.outer(t, w) + ph)
    return t, q, v, a


def _push_torque(true_model: pin.Model, q: np.ndarray, joint: int, point: np.ndarray,
                 force: np.ndarray) -> np.ndarray:
    """``J^T f`` of a world force at a point given in joint ``joint``'s frame."""
    data = true_model.createData()
    pin.forwardKinematics(true_model, data, q)
    pin.computeJointJacobians(true_model, data, q)
    oMj = data.oMi[joint]
    J = pin.getJointJacobian(true_model, data, joint, pin.LOCAL_WORLD_ALIGNED)
    lever = oMj.rotation @ point
    return J.T @ np.concatenate([force, np.cross(lever, force)])


def make_log(robot: forceobs.Robot, true_robot: forceobs.Robot, true_friction, *,
             T: float = 4.0, dt: float = 1e-3, push=None, rng=None,
             tau_std: float = 0.0) -> JointLog:
    """Sampled log of the true arm: ``tau = RNEA_true + tau_f_true - J^T f`` (+ noise)."""
    t, q, v, a = _motion(robot, T, dt)
    model, data = true_robot.model, true_robot.model.createData()
    tau = np.array([pin.rnea(model, data, q[k], v[k], a[k]) for k in range(len(t))])
    tau += true_friction.torque(v)
    tau_ext = np.zeros_like(tau)
    contact = np.zeros(len(t), bool)
    if push is not None:
        joint, point, force, t0, t1 = push
        contact = (t >= t0) & (t < t1)
        for k in np.flatnonzero(contact):
            tau_ext[k] = _push_torque(model, q[k], joint, point, force)
    tau -= tau_ext
    if tau_std:
        tau += rng.normal(0.0, tau_std, tau.shape)
    return JointLog(t, q, v, tau, tau_ext=tau_ext, contact=contact)


@pytest.fixture(scope="module")
def arm() -> forceobs.Robot:
    return forceobs.load_robot("ulna7")


@pytest.fixture(scope="module")
def wrong(arm):
    """The true arm: every link +4 % inertia, Fc +8 %, Fv -8 % (inside 5 % / 10 % bands)."""
    parts = perturb.link_parts(arm)
    true_robot = perturb.with_inertia_changes(arm, [(p, 0.04) for p in parts])
    fr = arm.friction
    assert isinstance(fr, CoulombViscous)
    true_fr = fr.scaled(fc=1.08, fv=0.92)
    return true_robot, true_fr


def test_bound_holds_and_is_tight_for_a_friction_error(arm) -> None:
    """Fc of one joint off by exactly its band: the residual reaches the bound but stays inside."""
    fr = arm.friction
    fc = np.ones(arm.nv)
    fc[1] = 1.1
    log = make_log(arm, arm, fr.scaled(fc=fc), T=3.0)
    r = estimate_residual(arm, log, gain=GAIN, torque_hold="linear")
    unc = Uncertainty(coulomb=0.1, viscous=0.0, mass=0.0, armature=0.0, stiction=False)
    th = thresholds(arm, log, r, uncertainty=unc, gain=GAIN, torque_hold="linear",
                    noise=np.full(arm.nv, 1e-4))
    ratio = np.abs(r[:, 1]) / th.bound[:, 1]
    assert ratio.max() < 1.0
    assert ratio.max() > 0.95          # the bound is the worst case, not a loose envelope
    assert not detect_in_residual(r, th).detected.any()


def test_no_false_alarm_with_the_model_wrong_inside_its_bands(arm, wrong, rng) -> None:
    true_robot, true_fr = wrong
    log = make_log(arm, true_robot, true_fr, rng=rng, tau_std=0.05)
    r = estimate_residual(arm, log, gain=GAIN, torque_hold="linear")
    th = thresholds(arm, log, r, gain=GAIN, torque_hold="linear",
                    uncertainty=Uncertainty(coulomb=0.1, viscous=0.1, mass=0.05, armature=0.0))
    det = detect_in_residual(r, th)
    assert det.detected.sum() == 0
    # the model error is real: a constant threshold at the noise level would alarm all along
    assert (np.abs(r) > 5 * th.sigma).mean() > 0.3
    # the noise estimate recovers the torque noise mapped through the filter (sigma_r); the
    # wrong arm's friction reversals (a step of 16 % of Fc each, spread by the smooth sign)
    # leak into it, up to +30 % on one joint here (tests/test_contact_noise.py: without model
    # error within 10 %)
    a = np.exp(-GAIN * 1e-3)
    expect = 0.05 * np.sqrt((1 - a) / (1 + a))
    np.testing.assert_allclose(th.sigma, expect, rtol=0.4)
    assert np.median(th.sigma) == pytest.approx(expect, rel=0.2)


@pytest.mark.parametrize("joint", [3, 5, 7])
def test_push_detected_quickly_and_isolated(arm, wrong, rng, joint) -> None:
    """A 30 N push on link `joint` from 1.5 s to 2.5 s: one event, short delay, right link."""
    true_robot, true_fr = wrong
    force = 30.0 * np.array([0.6, -0.48, 0.64])
    push = (joint, np.array([0.02, 0.03, 0.05]), force, 1.5, 2.5)
    log = make_log(arm, true_robot, true_fr, push=push, rng=rng, tau_std=0.05)
    r = estimate_residual(arm, log, gain=GAIN, torque_hold="linear")
    th = thresholds(arm, log, r, gain=GAIN, torque_hold="linear",
                    uncertainty=Uncertainty(coulomb=0.1, viscous=0.1, mass=0.05, armature=0.0))
    det = detect_in_residual(r, th)
    assert len(det.onset) == 1
    delay = log.t[det.onset[0]] - 1.5
    assert 0.0 <= delay < 0.1               # K = 50 1/s: about one time constant at most
    assert not det.detected[log.t < 1.5].any()
    assert not det.detected[log.t > 2.5 + 0.2].any()      # the residual decays within ~5/K
    iso = isolate(arm, log.q, r, det)
    inside = det.detected & log.contact
    assert (iso.link[inside] == joint).mean() > 0.95
    assert (iso.link[~det.detected] == -1).all()
    assert (iso.confidence[inside] > 0).mean() > 0.95
    assert ((iso.confidence >= 0) & (iso.confidence <= 1)).all()
    settled = inside & (log.t > 1.55)
    assert (iso.misfit[settled, joint] <= 1).all()
    k = int(np.flatnonzero(settled)[0])
    assert iso.candidates(k)[0] == joint and set(iso.candidates(k)) <= set(range(joint, 8))
    assert iso.candidates(int(np.flatnonzero(~det.detected)[0])) == []
    assert iso.names[joint] == [f.name for f in arm.model.frames
                                if f.parentJoint == joint and f.type == pin.FrameType.BODY][0]


def test_stuck_joint_band(arm) -> None:
    """A joint at rest may hold any friction up to Fc: its bound covers Fc, a moving one not."""
    t = np.arange(0.0, 1.0, 1e-3)
    q = np.tile(arm.neutral(), (len(t), 1))
    v = np.zeros_like(q)
    data = arm.model.createData()
    g = pin.computeGeneralizedGravity(arm.model, data, q[0])
    fr = arm.friction
    tau = np.tile(g + 0.9 * fr.Fc, (len(t), 1))          # static friction holds 0.9 Fc
    log = JointLog(t, q, v, tau)
    r = estimate_residual(arm, log, gain=GAIN)
    th = thresholds(arm, log, r, gain=GAIN, noise=np.zeros(arm.nv),
                    uncertainty=Uncertainty(coulomb=0.1, viscous=0.0, mass=0.0, armature=0.0))
    assert not detect_in_residual(r, th).detected.any()
    np.testing.assert_allclose(th.bound[-1], 1.1 * fr.Fc, rtol=1e-6)
    th0 = thresholds(arm, log, r, gain=GAIN, noise=np.zeros(arm.nv),
                     uncertainty=Uncertainty(coulomb=0.1, viscous=0.0, mass=0.0, armature=0.0,
                                             stiction=False))
    assert detect_in_residual(r, th0).detected.any()


def test_bad_input_is_named(arm) -> None:
    t = np.arange(0.0, 0.1, 1e-3)
    q = np.tile(arm.neutral(), (len(t), 1))
    log = JointLog(t, q, np.zeros_like(q), np.zeros_like(q))
    r = np.zeros_like(q)
    with pytest.raises(InvalidParameter, match="coulomb"):
        thresholds(arm, log, r, uncertainty=Uncertainty(coulomb=-0.1))
    with pytest.raises(InvalidParameter, match="residual"):
        thresholds(arm, log, r[:, :3])
    moving = make_log(arm, arm, arm.friction, T=0.3)
    r50 = estimate_residual(arm, moving, gain=50.0)
    with pytest.raises(InvalidParameter, match="gain, friction"):
        thresholds(arm, moving, r50, gain=200.0)          # bounds of another filter
    with pytest.raises(InvalidParameter, match="still_velocity"):
        Uncertainty(still_velocity=float("nan"))
    th = thresholds(arm, log, r, noise=np.ones(arm.nv))
    with pytest.raises(InvalidParameter, match="min_samples"):
        detect_in_residual(r, th, min_samples=0)
    with pytest.raises(InvalidParameter, match="thresholds"):
        isolate(arm, q, r, np.zeros(len(t), bool))


def test_calibration_recovers_the_size_of_the_model_error(arm) -> None:
    """Fc 8 % too low in the model, the bands' shape +-10 % Fc: the smallest clean factor is
    close to 0.8 (a little less, the noise margin takes some)."""
    fr = arm.friction
    log = make_log(arm, arm, fr.scaled(fc=1.08), T=3.0, rng=np.random.default_rng(5),
                   tau_std=0.02)
    shape = Uncertainty(coulomb=0.1, viscous=0.0, mass=0.0, armature=0.0)
    bands, factor = calibrate(arm, log, uncertainty=shape, gain=GAIN, torque_hold="linear",
                              margin=1.0)
    assert 0.65 < factor <= 0.8
    np.testing.assert_allclose(bands.coulomb, 0.1 * factor)
    # a contact in the "free" log cannot be calibrated away
    push = (4, np.array([0.0, 0.05, 0.05]), np.array([0.0, 30.0, 20.0]), 1.0, 2.0)
    pushed = make_log(arm, arm, fr, T=3.0, push=push)
    with pytest.raises(ForceobsError, match="no contact"):
        calibrate(arm, pushed, uncertainty=shape, gain=GAIN, torque_hold="linear",
                  max_factor=5.0)


def test_missing_payload_band(panda) -> None:
    """A 2 kg tool the model does not know: inside the bounds with a 2 kg payload band, far
    outside without it."""
    true_robot = panda.copy()
    f = true_robot.model.frames[true_robot.frame_id()]
    tool = f.placement.act(pin.Inertia(2.0, np.zeros(3), np.zeros((3, 3))))
    true_robot.model.inertias[f.parentJoint] = true_robot.model.inertias[f.parentJoint] + tool
    log = make_log(panda, true_robot, panda.friction, T=2.0, rng=np.random.default_rng(2),
                   tau_std=0.02)
    r = estimate_residual(panda, log, gain=GAIN, torque_hold="linear")
    kw = {"gain": GAIN, "torque_hold": "linear", "payload_mass": 2.0}
    none = Uncertainty(coulomb=0.0, viscous=0.0, mass=0.0, armature=0.0, payload=0.0)
    th = thresholds(panda, log, r, uncertainty=none, **kw)
    assert detect_in_residual(r, th).detected.mean() > 0.5
    band = Uncertainty(coulomb=0.0, viscous=0.0, mass=0.0, armature=0.0, payload=1.0)
    th = thresholds(panda, log, r, uncertainty=band, **kw)
    assert not detect_in_residual(r, th).detected.any()
    assert (np.abs(r) / th.bound).max() > 0.9       # the whole band is used: it is the error


def test_streaming_detector_equals_the_batch(arm, wrong) -> None:
    """ContactDetector.update gives the batch bounds and links; its alarm comes at the
    min_samples-th sample outside (the batch flags the run back to its first sample)."""
    from forceobs.observers.contact.online import ContactDetector

    true_robot, true_fr = wrong
    push = (6, np.array([0.03, 0.0, 0.04]), np.array([-15.0, 20.0, 10.0]), 0.6, 1.1)
    log = make_log(arm, true_robot, true_fr, push=push, T=1.5, rng=np.random.default_rng(9),
                   tau_std=0.05)
    unc = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.05, armature=0.1, payload=0.1)
    sigma = np.full(arm.nv, 0.01)
    kw = {"gain": GAIN, "torque_hold": "linear", "uncertainty": unc}
    r = estimate_residual(arm, log, gain=GAIN, torque_hold="linear")
    th = thresholds(arm, log, r, noise=sigma, **kw)
    det = detect_in_residual(r, th, merge=0.0)
    iso = isolate(arm, log.q, r, det)
    online = ContactDetector(arm, sigma, **kw).run(log)
    np.testing.assert_allclose(online["residual"], r, atol=1e-9)
    np.testing.assert_allclose(online["bound"], th.bound, rtol=1e-9, atol=1e-9)
    late = det.detected.copy()
    for a in det.onset:
        late[a:a + 1] = False                      # min_samples = 2: one sample later
    np.testing.assert_array_equal(online["detected"], late)
    np.testing.assert_array_equal(np.flatnonzero(online["onset"]), det.onset + 1)
    np.testing.assert_array_equal(online["link"][late], iso.link[late])
    np.testing.assert_allclose(online["confidence"][late], iso.confidence[late], atol=1e-9)
    assert (online["link"][late & log.contact] == 6).mean() > 0.9


def test_bands_from_identification_intervals(arm, tmp_path) -> None:
    """The larger side of each 95 % interval becomes the absolute band (hand-made file)."""
    import json

    names = arm.dof_names
    data = {"kind": "coulomb-viscous",
            "joints": {n: {"Fc": 3.0, "Fv": 3.0, "F0": 0.0} for n in names},
            "identification": {"confidence": 0.95, "joints": {
                n: {"Fc_ci": [2.8, 3.3], "Fv_ci": [2.9, 3.05], "F0_ci": [-0.1, 0.2]}
                for n in names}}}
    path = tmp_path / "friction.json"
    path.write_text(json.dumps(data))
    unc = Uncertainty.from_intervals(path, arm, mass=0.0, armature=0.0)
    np.testing.assert_allclose(unc.coulomb_abs, 0.3)
    np.testing.assert_allclose(unc.viscous_abs, 0.1)
    np.testing.assert_allclose(unc.offset, 0.2)
    assert np.all(np.asarray(unc.coulomb) == 0) and np.all(np.asarray(unc.viscous) == 0)
    del data["identification"]["joints"][names[2]]
    with pytest.raises(ForceobsError, match=names[2]):
        Uncertainty.from_intervals(data, arm)
    with pytest.raises(ForceobsError, match="identify"):
        Uncertainty.from_intervals({"joints": data["joints"]}, arm)


def test_euler_observer_bound_with_an_alternating_pole(arm) -> None:
    """Forward Euler at K h = 1.5: the residual rings in sign; the friction bound still holds
    it (one Coulomb error, exactly its band) and the streaming bound is the batch one."""
    from forceobs.observers.contact.online import ContactDetector

    fr = arm.friction
    fc = np.ones(arm.nv)
    fc[3] = 1.1
    log = make_log(arm, arm, fr.scaled(fc=fc), T=1.0, dt=1e-3)
    K = 1500.0
    kw = {"gain": K, "method": "euler", "torque_hold": "linear",
          "uncertainty": Uncertainty(coulomb=0.1, viscous=0.0, mass=0.0, armature=0.0,
                                     stiction=False)}
    r = estimate_residual(arm, log, gain=K, method="euler", torque_hold="linear")
    th = thresholds(arm, log, r, noise=np.full(arm.nv, 1e-5), **kw)
    assert (np.abs(r[:, 3]) <= th.bound[:, 3]).all()
    online = ContactDetector(arm, np.full(arm.nv, 1e-5), **kw).run(log)
    np.testing.assert_allclose(online["bound"], th.bound, rtol=1e-9, atol=1e-12)
