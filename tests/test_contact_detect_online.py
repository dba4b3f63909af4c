"""The streaming detector's inertia bounds from one kinematics pass (observers/contact/online.py).

``observers.parts`` gives the observer's response to every inertia part alone from the joint
Jacobians and their time variation (``PartResponses`` a sample at a time, ``part_responses``
over a log). The references here do not go through it nor through the product's filter: the
observer of tests/reference_observer.py (CRBA and Coriolis matrix a sample, the recursion as a
loop) on the model holding that part alone, and the streaming bounds rebuilt from that
reference filter (friction bands with ``|a|``, rotor inertias, inertia parts, noise).
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_observer as reference

import forceobs
from forceobs.observers.contact import ContactDetector, Uncertainty, thresholds
from forceobs.observers.contact.detect import FrictionBands
from forceobs.observers.momentum import estimate_residual
from forceobs.observers.parts import PartResponses, link_parts, part_responses, payload_part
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


def test_part_responses_against_the_reference_observer(case) -> None:
    """Every link part and the payload (ulna7: its payload frame; Panda: a point mass at the
    tool), at every sample, streaming and batch, to 1e-12 of the responses' scale."""
    robot, log = case
    parts = link_parts(robot) + [payload_part(robot)]
    want = np.array([reference.part_response(robot.model, p, log.t, log.q, log.v, GAIN)
                     for p in parts])
    stream = PartResponses(robot, parts, np.full(robot.nv, GAIN), "exact")
    got = np.array([stream.update(float(log.t[k]), log.q[k], log.v[k]).copy()
                    for k in range(len(log))]).transpose(1, 0, 2)
    batch = part_responses(robot, log, parts, np.full(robot.nv, GAIN))
    scale = np.abs(want).max()
    assert scale > 1.0                       # the parts are felt: N m, not rounding
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(batch, want, rtol=0, atol=1e-12 * scale)


def test_streaming_bounds_against_the_reference_filter(case) -> None:
    """The detector's bound per sample: the friction bands' bound (the reference recursion of
    the band with |a|), the rotor inertias' response, the inertia parts' sum_k c_k |dr_k| and
    the noise margin, each from tests/reference_observer.py; and the batch thresholds."""
    robot, log = case
    unc = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.05, armature=0.1, payload=0.2)
    sigma = np.full(robot.nv, 0.02)
    nv, zero = robot.nv, np.zeros_like(log.v)
    sliding, stuck = FrictionBands.resolve(robot.friction, nv, unc).errors(log.v)
    bands = sum(reference.filter_loop(log.t, zero, -b, None, GAIN, absolute=True)
                for b in (sliding, stuck))
    rotor = 0.1 * np.asarray(robot.model.armature, float) * log.v
    armature = np.abs(reference.filter_loop(log.t, rotor, zero, None, GAIN))
    mass = sum(0.05 * np.abs(reference.part_response(robot.model, p, log.t, log.q, log.v, GAIN))
               for p in link_parts(robot))
    mass = mass + 0.2 * np.abs(reference.part_response(robot.model, payload_part(robot), log.t,
                                                       log.q, log.v, GAIN))
    want = bands + armature + mass + 4.0 * sigma
    assert bands.max() > 0.1                  # felt: N m
    assert (armature.max() > 1e-3) == (np.asarray(robot.model.armature) > 0).any()  # ulna7 only
    online = ContactDetector(robot, sigma, uncertainty=unc, gain=GAIN).run(log)
    np.testing.assert_allclose(online["bound"], want, rtol=0, atol=1e-12 * np.abs(want).max())
    # and the batch detector, whose residual takes C^T v from a directional derivative
    r = estimate_residual(robot, log, gain=GAIN)
    th = thresholds(robot, log, r, uncertainty=unc, gain=GAIN, noise=sigma)
    np.testing.assert_allclose(th.bound, want, rtol=0, atol=1e-12 * np.abs(want).max())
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
