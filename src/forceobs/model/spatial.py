"""Wrench algebra shared by every estimator: moving wrenches between frames and points.

A wrench is ``[fx, fy, fz, mx, my, mz]`` (N, N m), as in ``pinocchio.Force``; the moment is taken
about the origin of the frame the wrench is expressed in. Single wrenches go through
``pinocchio.SE3.act``; series of shape (N, 6) through the equivalent 6x6 dual action matrices.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter

#: The reference frames of a wrench, a velocity or a Jacobian, by name (Pinocchio's enum).
REFERENCES = {
    "world": pin.ReferenceFrame.WORLD,
    "local": pin.ReferenceFrame.LOCAL,
    "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
}


def reference_frame(ref: str | pin.ReferenceFrame) -> pin.ReferenceFrame:
    """Pinocchio reference frame from ``world``/``local``/``local_world_aligned`` or the enum."""
    if isinstance(ref, pin.ReferenceFrame):
        return ref
    try:
        return REFERENCES[str(ref).lower()]
    except KeyError:
        raise InvalidParameter("reference", ref, f"use one of {', '.join(REFERENCES)}") from None


def reference_name(ref: str | pin.ReferenceFrame) -> str:
    """Lower-case name (``world``, ``local``, ``local_world_aligned``) of a reference frame."""
    r = reference_frame(ref)
    return next(k for k, v in REFERENCES.items() if v == r)



def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v]x`` of a vector (3,) or of a series (N, 3) -> (N, 3, 3)
    (``[v]x w = v x w``; the same matrix as ``pinocchio.skew``)."""
    v = np.asarray(v, float)
    if v.shape == (3,):
        x, y, z = v
        return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def cross(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    """``a x b`` along ``axis`` (length 3) of broadcasting arrays: ``numpy.cross`` without its
    axis bookkeeping. ``cross(d[:, :, None], M, axis=1)`` is ``[d]x M`` for (P, 3) and
    (P, 3, k)."""
    a, b = np.moveaxis(np.asarray(a, float), axis, 0), np.moveaxis(np.asarray(b, float), axis, 0)
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]], axis=axis)


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents ``t1, t2`` of unit normals ``n`` (3,) or (N, 3), each of that shape:
    ``t1`` along ``n x e`` (``e`` the x axis, or the y axis where ``|n_x| >= 0.9``) and
    ``t2 = n x t1``, so that ``(t1, t2, n)`` is right-handed."""
    n = np.asarray(normals, float)
    e = np.where((np.abs(n[..., 0]) < 0.9)[..., None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = np.cross(n, e)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, np.cross(n, t1)


def se3(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> pin.SE3:
    """``pinocchio.SE3`` from a rotation (3, 3) and a translation (3,) (default identity, zero)."""
    R = np.eye(3) if rotation is None else np.asarray(rotation, float)
    p = np.zeros(3) if translation is None else np.asarray(translation, float)
    return pin.SE3(R, p)


def dual_action(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Matrix that maps a wrench in frame B to frame A, for ``aMb = (R, p)``.

    Works on one placement (shapes (3, 3), (3,)) -> (6, 6), or on series (N, 3, 3), (N, 3) ->
    (N, 6, 6). Equal to ``pinocchio.SE3(R, p).toDualActionMatrix()``.
    """
    R = np.asarray(rotation, float)
    p = np.asarray(translation, float)
    X = np.zeros(R.shape[:-2] + (6, 6))
    X[..., :3, :3] = R
    X[..., 3:, 3:] = R
    X[..., 3:, :3] = skew(p) @ R
    return X


def transform_wrench(wrench: np.ndarray, aMb: pin.SE3 | tuple[np.ndarray, np.ndarray]
                     ) -> np.ndarray:
    """Express a wrench given in frame B in frame A (``aMb``), shape (6,) or (N, 6).

    Args:
        wrench: Wrench(es) in frame B, moment about B's origin.
        aMb: Placement of B in A, a ``pinocchio.SE3`` or ``(R, p)`` arrays (series allowed).
    """
    w = np.asarray(wrench, float)
    if isinstance(aMb, pin.SE3):
        if w.ndim == 1:
            return aMb.act(pin.Force(w)).vector.copy()
        X = aMb.toDualActionMatrix()
        return w @ X.T
    X = dual_action(*aMb)
    if X.ndim == 2:
        return w @ X.T
    return np.einsum("nij,nj->ni", X, w)


def shift_wrench(wrench: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Same wrench with its moment taken about a point ``offset`` away (same axes).

    ``m_new = m - offset x f``. Shapes (6,) with (3,), or (N, 6) with (3,) or (N, 3).
    """
    w = np.asarray(wrench, float).copy()
    r = np.broadcast_to(np.asarray(offset, float), w[..., :3].shape)
    w[..., 3:] -= np.cross(r, w[..., :3])
    return w


def change_reference(wrench: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                     source: str, target: str) -> np.ndarray:
    """Convert wrenches of a frame between Pinocchio references.

    Args:
        wrench: (6,) or (N, 6) wrench(es) acting at the frame, expressed in ``source``.
        rotation: World rotation of the frame, (3, 3) or (N, 3, 3).
        translation: World position of the frame origin in m, (3,) or (N, 3).
        source: ``world``, ``local`` or ``local_world_aligned``.
        target: Same choices.
    """
    src, dst = reference_name(source), reference_name(target)
    w = np.asarray(wrench, float)
    if src == dst:
        return w.copy()
    R = np.asarray(rotation, float)
    p = np.asarray(translation, float)
    Rt = np.swapaxes(R, -1, -2)
    # bring to local_world_aligned first
    if src == "local":
        w = np.concatenate([_rot(R, w[..., :3]), _rot(R, w[..., 3:])], axis=-1)
    elif src == "world":
        w = shift_wrench(w, p)
    if dst == "local":
        return np.concatenate([_rot(Rt, w[..., :3]), _rot(Rt, w[..., 3:])], axis=-1)
    if dst == "world":
        return shift_wrench(w, -p)
    return w


def line_of_action(wrench: np.ndarray, min_force: float = 0.5
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line of action of the force of a wrench: ``x = point + s direction``.

    Args:
        wrench: (6,) or (N, 6), moment about the origin of the frame it is expressed in.
        min_force: Smallest force in N whose line is located.

    Returns:
        ``point`` (on the line, closest to the origin, m), ``direction`` (unit), ``pitch`` (m,
        the torque about the line per unit force; 0 for a pure force): shapes (3,) or (N, 3), (N,).

    Raises:
        InvalidParameter: NaN, or a force below ``min_force`` (no line can be located).
    """
    from forceobs.errors import finite_array

    w = finite_array("wrench", wrench)
    f, m = w[..., :3], w[..., 3:]
    ok = np.linalg.norm(f, axis=-1) >= max(min_force, 1e-300)
    if not np.all(ok):
        i = int(np.argmin(ok)) if w.ndim > 1 else 0
        raise InvalidParameter("wrench", w[i].tolist() if w.ndim > 1 else w.tolist(),
                               f"force below min_force={min_force} N cannot be located; "
                               "drop those samples or lower min_force")
    f2 = np.sum(f * f, axis=-1)
    point = np.cross(f, m) / f2[..., None]
    pitch = np.sum(f * m, axis=-1) / f2
    return point, f / np.sqrt(f2)[..., None], pitch


def _rot(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", R, x)
