"""Table contact: Hunt-Crossley normal force and surface friction against hand-derived values."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import InvalidParameter
from forceobs.sim import Table


def tilted_table() -> Table:
    # normal tilted 0.3 rad about world x, yawed 0.5 rad: nothing is axis-aligned
    c, s = math.cos(0.3), math.sin(0.3)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    Rz = pin.rpy.rpyToMatrix(0.0, 0.0, 0.5)
    return Table(origin=[0.4, -0.1, 0.2], rotation=Rz @ Rx, size=(0.5, 0.3),
                 stiffness=2e5, exponent=1.5, damping=1e5, mu_s=0.4, mu_k=0.3,
                 slip_velocity=1e-3)


def test_normal_force_is_hunt_crossley():
    tb = tilted_table()
    n, tx = tb.rotation[:, 2], tb.rotation[:, 0]
    x = 1.2e-3                                    # m below the surface
    p = tb.origin + 0.05 * tx - x * n
    xdot = 0.02                                   # m/s into the surface
    f = tb.force(p, -xdot * n)
    expected = 2e5 * x ** 1.5 + 1e5 * x ** 1.5 * xdot     # eq. 3.1
    assert f @ n == pytest.approx(expected, rel=1e-12)
    assert np.linalg.norm(f - (f @ n) * n) < 1e-12   # no sliding, no tangential force


def test_no_pull_when_separating_and_none_off_the_table():
    tb = tilted_table()
    n = tb.rotation[:, 2]
    p = tb.origin - 1e-4 * n
    # leaving fast: k x^a + lambda x^a xdot < 0 -> the table does not pull
    assert np.all(tb.force(p, 10.0 * n) == 0)
    assert np.all(tb.force(tb.origin + 1e-3 * n, np.zeros(3)) == 0)           # above
    outside = tb.origin + 0.3 * tb.rotation[:, 0] - 1e-3 * n                  # lx/2 = 0.25
    assert np.all(tb.force(outside, np.zeros(3)) == 0)


def test_friction_opposes_sliding_with_coulomb_plus_viscous_magnitude():
    tb = tilted_table()
    R = tb.rotation
    n = R[:, 2]
    x = 1e-3
    p = tb.origin - x * n
    direction = (R[:, 0] + 2 * R[:, 1]) / math.sqrt(5)
    speed = 0.2                                   # >> slip velocity 1e-3
    f = tb.force(p, speed * direction)
    fn = 2e5 * x ** 1.5
    ft = f - (f @ n) * n
    assert f @ n == pytest.approx(fn, rel=1e-12)
    # eq. 3.2 with the slip corrected: mu_s F_n along -v_t plus mu_k v_t
    expected = -(0.4 * fn * speed / math.hypot(speed, 1e-3) + 0.3 * speed) * direction
    np.testing.assert_allclose(ft, expected, rtol=1e-12, atol=1e-12)
    assert ft @ direction < 0


def test_penetration_for_force_inverts_eq_4_1():
    tb = Table()
    x = tb.penetration_for_force(10.0)
    assert tb.stiffness * x ** tb.exponent == pytest.approx(10.0, rel=1e-12)


def test_round_trip_and_bad_values():
    tb = tilted_table()
    tb2 = Table.from_dict(tb.to_dict())
    np.testing.assert_allclose(tb2.rotation, tb.rotation)
    assert tb2.size == tb.size and tb2.mu_s == tb.mu_s
    with pytest.raises(InvalidParameter, match="rotation"):
        Table(rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidParameter, match="size"):
        Table(size=(0.5, -1))
    with pytest.raises(InvalidParameter, match="force"):
        Table().penetration_for_force(-1.0)
