"""Cylindrical pair of paper 000: geometry, contact states and the forward model of the F/T reading.

A sleeve (bore ``R``, length ``l_w``, near edge ``l_t`` below the wrist sensor) on the robot and a
vertical shaft on a stage. Readings ``[F1, F2, F3, M1, M2, M3]`` (N, N m) are the wrench the tool
puts on the sensor, in sensor axes (``F1`` up along the sleeve), moment about the sensor origin;
the contact plane has lateral ``n = (cos alpha, sin alpha, 0)`` and normal ``m = Z x n``, the
sleeve is tilted by ``theta`` about ``m`` and the sensor turned by ``beta`` about ``F1``.
Conventions in full: docs/pair.md.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.model.spatial import shift_wrench, transform_wrench

#: Contact types, in the order used for integer codes and confusion matrices.
STATES: tuple[str, ...] = ("null", "single", "line", "two_point")
#: Extra label of the classifier when the bands do not decide.
AMBIGUOUS = "ambiguous"
GRAVITY = 9.81


@dataclass(frozen=True)
class PairGeometry:
    """Geometry and parameters of the pair (defaults: the paper's rig, sec. 2.1 and 4).

    Attributes:
        l_t: Sensor origin to the near edge of the outer link, m (0.287).
        l_w: Length of the outer link, m (0.050).
        R: Inner radius of the outer link, m (0.015).
        r_inner: Radius of the inner link, m (0.0145: 29 mm across).
        mu: Friction coefficient between the links (0.145).
        m: Mass of the end-effector below the sensor, kg (9.513).
        l_g: Sensor origin to the tool's centre of mass along the axis, m. Not in the paper; ours.
        g: Gravity, m/s^2.
    """

    l_t: float = 0.287
    l_w: float = 0.050
    R: float = 0.015
    r_inner: float = 0.0145
    mu: float = 0.145
    m: float = 9.513
    l_g: float = 0.10
    g: float = GRAVITY

    def __post_init__(self) -> None:
        for name in ("l_t", "l_w", "R", "r_inner", "m", "g"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InvalidParameter(name, value, "must be a positive length/mass in SI units")
        if not np.isfinite(self.mu) or self.mu <= 0:
            raise InvalidParameter("mu", self.mu,
                                   "friction coefficient must be > 0 (eq. 1 divides by it)")
        if not np.isfinite(self.l_g) or self.l_g < 0:
            raise InvalidParameter("l_g", self.l_g, "centre-of-mass distance must be >= 0 m")
        if self.r_inner >= self.R:
            raise InvalidParameter("r_inner", self.r_inner,
                                   f"the inner link must be thinner than the outer bore R={self.R}")

    @property
    def clearance(self) -> float:
        """Radial clearance ``R - r_inner`` in m."""
        return self.R - self.r_inner

    @property
    def theta_max(self) -> float:
        """Largest misalignment in rad: ``atan(2 (R - r) / l_w)`` (about 1.15 deg, sec. 2.1)."""
        return float(np.arctan2(2.0 * self.clearance, self.l_w))

    @property
    def d_critical(self) -> tuple[float, float]:
        """The single-point d_values ``(l_t, l_t + l_w)`` in m (sec. 3, 4)."""
        return (self.l_t, self.l_t + self.l_w)

    def replace(self, **changes: float) -> PairGeometry:
        """A copy with some fields changed (e.g. a wrong friction coefficient)."""
        return PairGeometry(**{**asdict(self), **changes})

    def as_dict(self) -> dict[str, float]:
        """Plain dict (for settings / JSON)."""
        return asdict(self)


def _series(name: str, value: ArrayLike, n: int | None = None) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1:
        raise InvalidParameter(name, a.shape, "give a scalar or a 1-D series (N,)")
    if not np.isfinite(a).all():
        raise InvalidParameter(name, "NaN/inf", f"{name} must be finite (first bad index "
                               f"{int(np.argmax(~np.isfinite(a)))})")
    if n is not None and len(a) not in (1, n):
        raise InvalidParameter(name, a.shape, f"length must be 1 or {n}")
    return a


def broadcast_acceleration(name: str, value: ArrayLike | None, n: int) -> np.ndarray:
    """A world acceleration in m/s^2, one (3,) for all samples or one row per sample, as (n, 3).

    ``None`` is no acceleration (zeros).

    Raises:
        InvalidParameter: Another shape, or a NaN/inf; the message names ``name``.
    """
    if value is None:
        return np.zeros((n, 3))
    a = np.asarray(value, dtype=float)
    if a.shape == (3,):
        a = np.broadcast_to(a, (n, 3))
    if a.ndim != 2 or a.shape[1] != 3 or len(a) not in (1, n):
        raise InvalidParameter(name, a.shape,
                               f"give a world acceleration (3,) or ({n}, 3) in m/s^2")
    if not np.isfinite(a).all():
        raise InvalidParameter(name, "NaN/inf", "accelerations must be finite")
    return np.broadcast_to(a, (n, 3)).astype(float)


def layout(state: str | np.ndarray, sense: ArrayLike, force: ArrayLike, *, ratio: ArrayLike = 0.5,
           side: ArrayLike = -1, line_position: ArrayLike = 0.5,
           geometry: PairGeometry | None = None) -> dict[str, np.ndarray]:
    """Contact forces and depths of a contact state (the forward model's input).

    Args:
        state: ``null``, ``single``, ``line`` or ``two_point`` (scalar or (N,) array of names).
        sense: ``+1`` / ``-1``: sign of the misalignment theta (which edge each side touches).
        force: Size of the contact, N: the single/line force, or ``f_a`` for two-point contact.
        ratio: Two-point contact: ``f_b = ratio * f_a``.
        side: Single/line contact: ``-1`` touches with A (the ``-n`` wall), ``+1`` with B.
        line_position: Line contact: resultant at ``l_t + line_position * l_w`` (0..1 exclusive).
        geometry: The pair (default :class:`PairGeometry`).

    Returns:
        ``f_a, f_b`` (N,) in N and ``d_a, d_b`` (N,) in m (depths of the forces below the sensor).
    """
    geo = geometry or PairGeometry()
    states = np.atleast_1d(np.asarray(state, dtype=str))
    n = len(states)
    bad = [s for s in set(states.tolist()) if s not in STATES]
    if bad:
        raise InvalidParameter("state", bad[0], f"use one of {', '.join(STATES)}")
    sense_ = np.broadcast_to(np.sign(_series("sense", sense, n)), (n,))
    if (sense_ == 0).any():
        raise InvalidParameter("sense", 0, "sense must be +1 or -1")
    f = np.broadcast_to(_series("force", force, n), (n,))
    if (f < 0).any():
        raise InvalidParameter("force", float(f.min()), "contact forces are >= 0 N")
    k = np.broadcast_to(_series("ratio", ratio, n), (n,))
    s = np.broadcast_to(np.sign(_series("side", side, n)), (n,))
    lp = np.broadcast_to(_series("line_position", line_position, n), (n,))
    near, far = geo.l_t, geo.l_t + geo.l_w
    # positive sense: A at the near edge, B at the far edge (eq. 5); negative: swapped (eq. 6)
    da_edge = np.where(sense_ > 0, near, far)
    db_edge = np.where(sense_ > 0, far, near)
    f_a = np.zeros(n)
    f_b = np.zeros(n)
    single, line, two = states == "single", states == "line", states == "two_point"
    on_a = s < 0
    f_a[(single | line) & on_a] = f[(single | line) & on_a]
    f_b[(single | line) & ~on_a] = f[(single | line) & ~on_a]
    f_a[two] = f[two]
    f_b[two] = (k * f)[two]
    d_line = near + lp * geo.l_w
    d_a = np.where(line, d_line, da_edge)
    d_b = np.where(line, d_line, db_edge)
    return {"f_a": f_a, "f_b": f_b, "d_a": d_a, "d_b": d_b}


def contact_frame(alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lateral ``n`` and normal ``m`` of the contact plane in world axes, each (N, 3)."""
    a = np.asarray(alpha, float)
    n = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1)
    m = np.stack([-np.sin(a), np.cos(a), np.zeros_like(a)], axis=-1)
    return n, m


def sensor_rotation(theta: ArrayLike, alpha: ArrayLike = 0.0, beta: ArrayLike = 0.0) -> np.ndarray:
    """World rotation of the sensor axes ``[F1 F2 F3]`` (columns), shape (N, 3, 3).

    The sleeve is rotated by ``theta`` about the contact-plane normal ``m`` and the sensor by
    ``beta`` about its own axis, so that ``n = cos(beta) F2 - sin(beta) F3``.
    """
    th, al, be = np.broadcast_arrays(*(np.atleast_1d(np.asarray(x, float))
                                       for x in (theta, alpha, beta)))
    n0, m0 = contact_frame(al)
    z = np.broadcast_to([0.0, 0.0, 1.0], n0.shape)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    # rotation about m by theta: z -> c z + s (m x z) = c z + s n ; n -> c n - s z
    e1 = c * z + s * n0
    nt = c * n0 - s * z
    cb, sb = np.cos(be)[:, None], np.sin(be)[:, None]
    e2 = cb * nt + sb * m0
    e3 = cb * m0 - sb * nt
    return np.stack([e1, e2, e3], axis=-1)


def ft_reading(geometry: PairGeometry, f_a: ArrayLike, f_b: ArrayLike, d_a: ArrayLike,
               d_b: ArrayLike, *, theta: ArrayLike, alpha: ArrayLike = 0.0, beta: ArrayLike = 0.0,
               tool_acceleration: ArrayLike | None = None, spin: ArrayLike = 0.0,
               mu: float | None = None, motion: ArrayLike = 1.0) -> np.ndarray:
    """F/T reading ``[F1, F2, F3, M1, M2, M3]`` produced by given contact forces (ground truth).

    Exact statics plus the tool's inertia: horizontal contact normals, sliding friction ``mu f``
    against ``motion``, axial-spin friction ``mu f`` along ``m`` (sec. 5), gravity at ``l_g``.

    Args:
        f_a, f_b: Normal contact forces at A and B, N, (N,) or scalars, >= 0.
        d_a, d_b: Depth of each force below the sensor origin along the sleeve axis, m.
        theta: Signed misalignment, rad (its sign is the sense).
        alpha, beta: Contact-plane angle from ``X_p`` and sensor turn about ``F1``, rad.
        tool_acceleration: Tool linear acceleration (world, m/s^2), (3,) or (N, 3).
        spin: Sign (or factor in [-1, 1]) of the sleeve's rotation about its axis.
        mu: True friction coefficient, scalar or (N,) (default ``geometry.mu``).
        motion: Axial motion, ``+1`` up (the paper's, friction down) or ``-1`` down.

    Returns:
        The reading, (N, 6), in N and N m, sensor axes, about the sensor origin.
    """
    fa = _series("f_a", f_a)
    n = len(fa)
    for name, arr in (("f_b", f_b), ("d_a", d_a), ("d_b", d_b), ("theta", theta),
                      ("alpha", alpha), ("beta", beta), ("spin", spin)):
        n = max(n, len(_series(name, arr)))
    b = lambda name, x: np.broadcast_to(_series(name, x, n), (n,))  # noqa: E731
    mu_ = b("mu", geometry.mu if mu is None else mu)[:, None]
    if (mu_ < 0).any():
        raise InvalidParameter("mu", float(mu_.min()), "friction coefficient must be >= 0")
    fa, fb = b("f_a", f_a), b("f_b", f_b)
    if (fa < 0).any() or (fb < 0).any():
        raise InvalidParameter("f_a/f_b", float(min(fa.min(), fb.min())),
                               "normal forces are >= 0 N")
    da, db = b("d_a", d_a), b("d_b", d_b)
    if (da < 0).any() or (db < 0).any():
        raise InvalidParameter("d_a/d_b", float(min(da.min(), db.min())), "depths are >= 0 m")
    th, al, be, sp = b("theta", theta), b("alpha", alpha), b("beta", beta), b("spin", spin)
    mo = b("motion", motion)
    if not np.isin(mo, (-1.0, 1.0)).all():
        raise InvalidParameter("motion", float(mo[~np.isin(mo, (-1.0, 1.0))][0]),
                               "give +1 (sleeve moving up) or -1 (down)")
    acc = broadcast_acceleration("tool_acceleration", tool_acceleration, n)
    Rs = sensor_rotation(th, al, be)
    e1 = Rs[:, :, 0]
    n0, m0 = contact_frame(al)
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    nt = c * n0 - s * np.array([0.0, 0.0, 1.0])
    z = np.array([0.0, 0.0, 1.0])
    total = np.zeros((n, 6))
    for f, d, side, tang in ((fa, da, -1.0, 1.0), (fb, db, 1.0, -1.0)):
        r = -d[:, None] * e1 + side * geometry.R * nt          # contact point, world axes
        force = (side * f)[:, None] * n0 - (mo[:, None] * mu_) * f[:, None] * z \
            + mu_ * (tang * sp * f)[:, None] * m0
        total += shift_wrench(np.hstack([force, np.zeros((n, 3))]), -r)
    r_g = -geometry.l_g * e1
    body = -geometry.m * geometry.g * z - geometry.m * acc     # gravity minus inertia
    total += shift_wrench(np.hstack([body, np.zeros((n, 3))]), -r_g)
    # world axes at the sensor origin -> sensor axes: sMw = (R^T, 0)
    return transform_wrench(total, (np.swapaxes(Rs, 1, 2), np.zeros((n, 3))))


def check_rotations(rotation: ArrayLike, name: str = "sensor_rotation", tol: float = 1e-6
                    ) -> np.ndarray:
    """Validate rotation matrices (3, 3) or (N, 3, 3): finite, orthonormal, determinant +1.

    Returns:
        (N, 3, 3) floats.
    """
    Rs = np.asarray(rotation, dtype=float)
    if Rs.shape == (3, 3):
        Rs = Rs[None]
    if Rs.ndim != 3 or Rs.shape[1:] != (3, 3) or not np.isfinite(Rs).all():
        raise InvalidParameter(name, Rs.shape, "give finite rotations (3, 3) or (N, 3, 3)")
    err = np.abs(np.einsum("nki,nkj->nij", Rs, Rs) - np.eye(3)).max(axis=(1, 2))
    bad = (err > tol) | (np.linalg.det(Rs) < 0)
    if bad.any():
        k = int(np.argmax(bad))
        raise InvalidParameter(f"{name}[{k}]", np.round(Rs[k], 6).tolist(),
                               "is not a rotation (R^T R = I, det R = +1); pass the sensor's "
                               "world rotation, e.g. from robot.dynamics.frame_placement_batch")
    return Rs


def signed_geometry(geometry: PairGeometry, motion: float) -> PairGeometry:
    """The pair with the sliding friction signed by the motion: ``mu -> motion * mu``.

    The equations of paper 000 assume the sleeve moves up (friction ``mu f`` down on it); moving
    down flips that force, which is the same as a negative ``mu`` in eq. (1)-(36). Internal: the
    copy bypasses the ``mu > 0`` check on purpose.
    """
    if motion == 1.0:
        return geometry
    if motion != -1.0:
        raise InvalidParameter("motion", motion, "give +1 (sleeve moving up) or -1 (down)")
    g = copy.copy(geometry)
    object.__setattr__(g, "mu", -geometry.mu)
    return g


def gravity_wrench(geometry: PairGeometry, rotation: ArrayLike) -> np.ndarray:
    """The tool's weight as the sensor reads it, (N, 6), for sensor world rotations (N, 3, 3).

    Weight ``-m g Z`` at the centre of mass ``l_g`` below the sensor on the ``F1`` axis.
    """
    Rs = np.asarray(rotation, dtype=float)
    if Rs.shape == (3, 3):
        Rs = Rs[None]
    Rs = check_rotations(Rs)
    n = len(Rs)
    weight = np.zeros((n, 6))
    weight[:, 2] = -geometry.m * geometry.g
    w = shift_wrench(weight, geometry.l_g * Rs[:, :, 0])
    return transform_wrench(w, (np.swapaxes(Rs, 1, 2), np.zeros((n, 3))))


def level_readings(readings: np.ndarray, geometry: PairGeometry, rotation: ArrayLike) -> np.ndarray:
    """Readings as a vertical sensor would give them: remove the weight seen at ``rotation``,
    add it back along ``-F1`` (so eq. 1-4, 15-18 still see ``-m g`` in ``F1``).

    ``rotation`` is the sensor's world rotation (N, 3, 3), e.g. from
    ``robot.dynamics.frame_placement_batch``; it cancels the weight that a tilt leaks into ``F2``,
    ``F3`` and the moments (``m g sin(theta)``, ``m g l_g sin(theta)``).
    """
    w = np.asarray(readings, float)
    G = gravity_wrench(geometry, rotation)
    if len(G) not in (1, len(w)):
        raise InvalidParameter("sensor_rotation", np.shape(rotation),
                               f"give one rotation or {len(w)} of them")
    out = w - G
    out[:, 0] -= geometry.m * geometry.g
    return out


def state_reading(state: str | np.ndarray, sense: ArrayLike, force: ArrayLike, *,
                  theta: ArrayLike = 0.0, alpha: ArrayLike = 0.0, beta: ArrayLike = 0.0,
                  ratio: ArrayLike = 0.5, side: ArrayLike = -1, line_position: ArrayLike = 0.5,
                  tool_acceleration: ArrayLike | None = None, spin: ArrayLike = 0.0,
                  mu: float | None = None, geometry: PairGeometry | None = None) -> np.ndarray:
    """F/T reading of a contact state: :func:`layout` then :func:`ft_reading`.

    Args:
        state, sense, force, ratio, side, line_position: As :func:`layout`.
        theta: Size of the misalignment in rad (>= 0); the tilt is ``sense * theta``.
        alpha, beta, tool_acceleration, spin, mu: As :func:`ft_reading`.
        geometry: The pair (default :class:`PairGeometry`).

    Returns:
        Readings (N, 6) ``[F1, F2, F3, M1, M2, M3]`` in N and N m, sensor axes.
    """
    geo = geometry or PairGeometry()
    th = _series("theta", theta)
    if (th < 0).any():
        raise InvalidParameter("theta", float(th.min()), "give the size (>= 0); the sign is sense")
    lay = layout(state, sense, force, ratio=ratio, side=side, line_position=line_position,
                 geometry=geo)
    tilt = np.sign(_series("sense", sense)) * th
    return ft_reading(geo, **lay, theta=tilt, alpha=alpha, beta=beta,
                      tool_acceleration=tool_acceleration, spin=spin, mu=mu)
