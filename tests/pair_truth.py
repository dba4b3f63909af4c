"""The cylindrical pair's F/T reading written from the statics of the sleeve, for the tests (not
the package's forward model, :func:`forceobs.sensors.pair.model.ft_reading`).

Conventions of docs/pair.md: the reading is the wrench the tool puts on the sensor (contact forces,
weight, minus inertia), in sensor axes, moment about the sensor origin. World ``z`` up along the
shaft; contact-plane lateral ``n = (cos alpha, sin alpha, 0)``, normal ``m = z x n``; the sleeve is
tilted by ``theta`` about ``m``, the sensor turned by ``beta`` about its own axis; A lies on the
``-n`` wall, B on the ``+n`` wall.
"""

from __future__ import annotations

import numpy as np

LT, LW, MU, R, M, G, LG = 0.287, 0.050, 0.145, 0.015, 9.513, 9.81, 0.10


def axes(theta: float = 0.0, alpha: float = 0.0, beta: float = 0.0) -> np.ndarray:
    """The sensor's world rotation (columns F1, F2, F3 in world axes)."""
    z = np.array([0.0, 0.0, 1.0])
    n = np.array([np.cos(alpha), np.sin(alpha), 0.0])
    m = np.cross(z, n)
    e1 = np.cos(theta) * z + np.sin(theta) * n          # sleeve axis, tilted towards n
    nt = np.cos(theta) * n - np.sin(theta) * z          # n carried along by the tilt
    e2 = np.cos(beta) * nt + np.sin(beta) * m           # so that nt = cos(b) F2 - sin(b) F3
    return np.column_stack([e1, e2, np.cross(e1, e2)])


def reading(f_a: float, f_b: float, d_a: float, d_b: float, *, theta: float = 0.0,
            alpha: float = 0.0, beta: float = 0.0, acc=(0.0, 0.0, 0.0), spin: float = 0.0,
            mu: float = MU, motion: float = 1.0) -> np.ndarray:
    """Reading (6,) for normal forces ``f_a``, ``f_b`` (N) at depths ``d_a``, ``d_b`` (m) below the
    sensor along the sleeve axis. Sliding friction ``mu f`` against the motion (+1: the sleeve
    moves up, friction down); the tangential friction of an axial rotation ``mu f spin`` along
    ``+m`` at A, ``-m`` at B; the tool's acceleration ``acc`` (world, m/s^2)."""
    Rs = axes(theta, alpha, beta)
    e1 = Rs[:, 0]
    z = np.array([0.0, 0.0, 1.0])
    n = np.array([np.cos(alpha), np.sin(alpha), 0.0])
    m = np.cross(z, n)
    nt = np.cos(theta) * n - np.sin(theta) * z
    force, moment = np.zeros(3), np.zeros(3)
    for f, d, side in ((f_a, d_a, -1.0), (f_b, d_b, 1.0)):
        r = -d * e1 + side * R * nt                      # on the rim of the bore
        fc = side * f * n - motion * mu * f * z - side * spin * mu * f * m
        force, moment = force + fc, moment + np.cross(r, fc)
    body = -M * G * z - M * np.asarray(acc, float)      # weight minus inertia at l_g
    force, moment = force + body, moment + np.cross(-LG * e1, body)
    return np.r_[Rs.T @ force, Rs.T @ moment]
