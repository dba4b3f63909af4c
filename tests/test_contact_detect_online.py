"""The streaming detector's inertia bounds from one kinematics pass (observers/contact/online.py).

``PartObservers`` gives the observer's response to every inertia part alone from the joint
Jacobians and their time variation. The references here do not go through it: one
:class:`MomentumObserver` per part on the model holding that part alone (RNEA for ``M v``, the
Coriolis matrix for ``C^T v``), and the batch thresholds with their inertia part recomputed from
the exact per-sample terms (Pinocchio's CRBA and Coriolis matrix; the batch's own ``C^T v`` is a
directional derivative, 1e-10 off).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.observers.contact import ContactDetector, Uncertainty, thresholds
from forceobs.observers.contact.online import PartObservers
from forceobs.observers.momentum import (
    MomentumObserver,
    MomentumTerms,
    estimate_residual,
    filter_residual,
    momentum_increments,
)
from forceobs.sensitivity import perturb
from forceobs.sim.pushes import Push, simulate_pushes

GAIN = 50.0
Q0 = {"ulna7": np.array([0.3, 0.5, 0.2, -1.0, 0.3, 0.6, 0.0]),
      "panda": np.array([0.2, -0.4, 0.1, -2.0, 0.2, 1.6, 0.5])}
LINK = {"ulna7": "link5", "panda": "panda_link5"}


def _log(robot: forceobs.Robot, name: str):
    """0.4 s of the arm moving, a 30 N push on its fifth link from 0.15 s, encoder noise."""
    push = Push(LINK[name], [0.0, 0.03, 0.04], [5.0, -25.0, 15.0], start=0.15, duration=0.2,
                rise=0.03)
    return simulate_pushes(robot, [push], q0=Q0[name], duration=0.4, amplitude=0.3,
                           frequency=0.8, noise="encoder", seed=4)


@pytest.fixture(scope="module", params=["ulna7", "panda"])
def case(request):
    robot = forceobs.load_robot(request.param)
    return robot, _log(robot, request.param)


def _exact_part_response(robot: forceobs.Robot, part, log) -> np.ndarray:
    """The observer's residual on the model holding ``part`` alone, from exact terms."""
    sub = perturb.only_part(robot, part)
    model, data = sub.model, sub.model.createData()
    p = np.empty_like(log.v)
    w = np.empty_like(log.v)
    for k in range(len(log)):
        q, v = log.q[k], log.v[k]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        p[k] = M @ v
        w[k] = v @ pin.computeCoriolisMatrix(model, data, q, v) \
            - pin.computeGeneralizedGravity(model, data, q)
    dy = momentum_increments(MomentumTerms(p, w), log.t, log.v, np.zeros_like(log.v), None)
    return filter_residual(dy, np.diff(log.t), np.full(robot.nv, GAIN))


def test_part_responses_equal_one_observer_per_part(case) -> None:
    """Every link part and the payload (ulna7: its payload frame; Panda: a point mass at the
    tool), at every sample, to 1e-12 of the responses' scale."""
    robot, log = case
    parts = perturb.link_parts(robot) + [perturb.payload_part(robot)]
    fast = PartObservers(robot, parts, np.full(robot.nv, GAIN), "exact")
    ref = [MomentumObserver(perturb.only_part(robot, p), GAIN, None) for p in parts]
    zero = np.zeros(robot.nv)
    got = np.array([fast.update(float(log.t[k]), log.q[k], log.v[k]).copy()
                    for k in range(len(log))])
    want = np.array([[o.update(log.t[k], log.q[k], log.v[k], zero) for o in ref]
                     for k in range(len(log))])
    scale = np.abs(want).max()
    assert scale > 1.0                       # the parts are felt: N m, not rounding
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)


def test_streaming_bounds_equal_the_batch_to_1e_12(case) -> None:
    """The detector's bound per sample is the batch thresholds' (friction, stiction, rotor
    inertia, noise) plus the inertia bound sum_k c_k |dr_k| of the exact part responses."""
    robot, log = case
    unc = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.05, armature=0.1, payload=0.2)
    sigma = np.full(robot.nv, 0.02)
    r = estimate_residual(robot, log, gain=GAIN)
    no_inertia = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.0, armature=0.1)
    rest = thresholds(robot, log, r, uncertainty=no_inertia, gain=GAIN, noise=sigma).bound
    parts = perturb.link_parts(robot)
    mass = sum(0.05 * np.abs(_exact_part_response(robot, p, log)) for p in parts)
    mass = mass + 0.2 * np.abs(_exact_part_response(robot, perturb.payload_part(robot), log))
    want = rest + mass
    online = ContactDetector(robot, sigma, uncertainty=unc, gain=GAIN).run(log)
    np.testing.assert_allclose(online["bound"], want, rtol=0, atol=1e-12 * np.abs(want).max())
    # and the batch detector itself, whose C^T v is a directional derivative (1e-10)
    th = thresholds(robot, log, r, uncertainty=unc, gain=GAIN, noise=sigma)
    np.testing.assert_allclose(online["bound"], th.bound, rtol=0,
                               atol=1e-9 * np.abs(want).max())
    # the push is seen, on its link or a more proximal one that explains it as well
    assert online["detected"][(log.t > 0.2) & (log.t < 0.35)].mean() > 0.5
    assert not online["detected"][log.t < 0.15].any()


def test_no_inertia_band_and_a_frozen_clock(case) -> None:
    """Without inertia bands the detector needs no part observer; a time that does not
    increase is refused by name."""
    robot, log = case
    unc = Uncertainty(mass=0.0, payload=0.0)
    det = ContactDetector(robot, np.full(robot.nv, 0.02), uncertainty=unc, gain=GAIN)
    out = det.run(log.slice(0, 50))
    assert np.isfinite(out["bound"]).all() and (out["bound"] > 0).all()
    with pytest.raises(forceobs.ForceobsError, match="must increase"):
        det.update(log.t[49], log.q[49], log.v[49], log.tau[49])
