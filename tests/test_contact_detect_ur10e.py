"""Detection on the real UR10e logs (Mamedov & Mikhel 2020, ../shared/data/ur10e).

The robot: the shipped ``ur10e`` (the dataset's URDF with the published identified rigid-body
parameters pi_rgd, rotor inertias pi_drvs as armature and friction pi_frcn); torque = drive gain
x measured current (read with numpy; the README of the data gives the columns). The bands:
friction +-20 % (it drifts with temperature), link inertias +-10 %, rotor inertias +-20 %,
friction offset +-0.5 N m; the noise is measured on the 30 s excitation run (contact-free, the
run the parameters were identified on). The push windows were counted by hand on the residual
and joint velocity plots (docs/detection.md shows them)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import forceobs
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

DRIVE_GAINS = np.array([10.0, 10.6956, 8.4566, 9.0029, 9.4800, 10.1232])
GAIN = 10.0
BANDS = Uncertainty(coulomb=0.2, viscous=0.2, mass=0.1, armature=0.2, offset=0.5)
#: Hand-counted push windows in ur-20_01_22-push_pose_1.csv, s (controller clock).
PUSHES = [(202.4, 204.0), (205.0, 206.7), (208.5, 210.4), (212.3, 214.3)]


def ur10e_robot() -> forceobs.Robot:
    """The shipped ur10e (the dataset's URDF with its published parameters), its friction's
    sign smoothed over 0.01 rad/s: a joint creeping at the 0.1 mrad/s velocity quantum does not
    slide, and an exact sign would compensate a full Coulomb torque on that noise."""
    robot = forceobs.load_robot("ur10e")
    friction = robot.friction
    assert isinstance(friction, CoulombViscous)
    robot.friction = CoulombViscous(friction.joint_names, friction.Fc, friction.Fv, friction.F0,
                                    velocity_scale=0.01)
    return robot


def ur10e_log(path: Path) -> JointLog:
    a = np.loadtxt(path, delimiter=",")
    return JointLog(a[:, 0], a[:, 1:7], a[:, 7:13], a[:, 13:19] * DRIVE_GAINS)


@pytest.fixture(scope="module")
def setup(ur10e_data):
    robot = ur10e_robot()
    free = ur10e_log(ur10e_data / "ur-20_02_10-30sec_12harm.csv")
    return robot, free


def _run(robot, free, log):
    r = estimate_residual(robot, log, gain=GAIN)
    th = thresholds(robot, log, r, uncertainty=BANDS, gain=GAIN, noise=free)
    return r, th, detect_in_residual(r, th)


def test_no_alarm_on_contact_free_motion(setup, ur10e_data) -> None:
    robot, free = setup
    for name in ("ur-20_01_17-ptp_10_points.csv", "ur-20_02_10-30sec_12harm.csv"):
        log = ur10e_log(ur10e_data / name)
        r, th, det = _run(robot, free, log)
        assert not det.detected.any(), (name, det.events)
        # the bounds move with the motion: not one constant per joint
        assert (th.bound.max(axis=0) > 1.5 * th.bound.min(axis=0)).all()


def test_every_push_detected(setup, ur10e_data) -> None:
    robot, free = setup
    log = ur10e_log(ur10e_data / "ur-20_01_22-push_pose_1.csv")
    r, th, det = _run(robot, free, log)
    onsets = log.t[det.onset]
    for a, b in PUSHES:
        assert ((onsets >= a) & (onsets < b)).sum() == 1, (a, b, det.events)
    inside = np.zeros(len(log), bool)
    for a, b in PUSHES:
        inside |= (log.t >= a) & (log.t < b)
    assert not det.detected[~inside].any(), det.events
    # each push leaves the bound by a margin (push 1, sideways on the shoulder, by the least)
    for a, b in PUSHES:
        w = (log.t >= a) & (log.t < b)
        assert det.ratio[w].max() > 1.15
    iso = isolate(robot, log.q, r, det)
    assert (iso.link[det.detected] >= 1).all()
    assert (iso.link[~det.detected] == -1).all()


def test_bands_calibrated_on_the_excitation_run_carry_over(setup, ur10e_data) -> None:
    """One factor on the bands' shape, the smallest that keeps the excitation run clean (x 1.1):
    the validation run stays clean and every push is still detected."""
    robot, free = setup
    shape = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.1, armature=0.2, offset=0.5)
    bands, factor = calibrate(robot, free, uncertainty=shape, gain=GAIN)
    # the 10 % shape is about right for the fast excitation (the smallest clean factor is
    # near 1 with the noise measured on the run itself)
    assert 1.0 < factor < 3.0
    for name, pushes in (("ur-20_01_17-ptp_10_points.csv", []),
                         ("ur-20_01_22-push_pose_1.csv", PUSHES)):
        log = ur10e_log(ur10e_data / name)
        r = estimate_residual(robot, log, gain=GAIN)
        th = thresholds(robot, log, r, uncertainty=bands, gain=GAIN, noise=free)
        det = detect_in_residual(r, th)
        onsets = log.t[det.onset]
        assert len(onsets) == len(pushes)
        for a, b in pushes:
            assert ((onsets >= a) & (onsets < b)).sum() == 1


def test_noise_measured_on_the_log_itself(setup, ur10e_data) -> None:
    """Without a free run the noise is measured on the monitored log (robust to the pushes):
    the same four alarms, none on the ptp run."""
    robot, _ = setup
    for name, n in (("ur-20_01_17-ptp_10_points.csv", 0), ("ur-20_01_22-push_pose_1.csv", 4)):
        log = ur10e_log(ur10e_data / name)
        r = estimate_residual(robot, log, gain=GAIN)
        det = detect_in_residual(r, thresholds(robot, log, r, uncertainty=BANDS, gain=GAIN))
        assert len(det.onset) == n, (name, det.events)
