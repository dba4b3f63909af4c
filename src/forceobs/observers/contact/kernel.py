"""Compiled (numba, cached) kernels of contact localization and isolation (docs/contact.md).

The cone least squares, a point's score, the point Jacobian, the line-of-action search and the
link test's wrench least squares. They check no shapes (a compiled loop reads out of bounds
silently): the callers in :mod:`.localize` and :mod:`.isolate` pass consistent arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _solve3(H: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover (jit)
    """``out = H^+ x`` for a symmetric positive semi-definite 3x3 ``H`` and ``x`` in its range
    (normal equations ``A A^T f = A r``): an LDL^T factorisation, the largest diagonal first,
    in which a pivot under ``1e-11`` of the largest diagonal counts as zero (for a
    semi-definite matrix its whole row of the Schur complement is then rounding). A
    rank-deficient ``H`` (a point whose Jacobian does not reach every direction) gets a
    bounded solution with the same cost, not one blown up along its null space."""
    i0, i1, i2 = 0, 1, 2
    if H[i1, i1] > H[i0, i0]:
        i0, i1 = i1, i0
    if H[i2, i2] > H[i1, i1]:
        i1, i2 = i2, i1
    if H[i1, i1] > H[i0, i0]:
        i0, i1 = i1, i0
    a = H[i0, i0]
    tol = 1e-11 * a + 1e-300
    if not a > tol:
        out[0] = out[1] = out[2] = 0.0
        return
    b, c = H[i0, i1], H[i0, i2]
    l10, l20 = b / a, c / a
    s11 = H[i1, i1] - l10 * b
    s12 = H[i1, i2] - l10 * c
    s22 = H[i2, i2] - l20 * c
    if s11 > tol:
        l21, inv1 = s12 / s11, 1.0 / s11
        d2 = s22 - l21 * s12
    else:
        l21, inv1, d2 = 0.0, 0.0, s22
    inv2 = 1.0 / d2 if d2 > tol else 0.0
    z0 = x[i0]
    z1 = x[i1] - l10 * z0
    z2 = (x[i2] - l20 * z0 - l21 * z1) * inv2
    z1 *= inv1
    z0 /= a
    w1 = z1 - l21 * z2
    out[i0] = z0 - l10 * w1 - l20 * z2
    out[i1] = w1
    out[i2] = z2


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _cone_one(H: np.ndarray, b: np.ndarray, c0: float, D: np.ndarray,  # noqa: PLR0913
              F: np.ndarray, q: int, f: np.ndarray, work: np.ndarray) -> float:  # pragma: no cover
    """The cone least squares of one point: ``f`` (3,) is written, the cost returned.

    The cone is row ``q`` of the edges ``D`` and facet normals ``F`` (P, m, 3). The optimum of
    the convex problem is the unconstrained one when it lies in the cone (all facet normals,
    pointing inwards, see it on their positive side); otherwise the
    best of the edges, the facets ``{d_k, d_k+1}`` (a 2x2 least squares with both multipliers
    >= 0) and the apex ``f = 0``. ``work`` is scratch of shape (3, m). Edges along which ``H``
    vanishes to rounding (below ``1e-12 trace(H)``) carry no force, and a facet whose two edges
    act nearly alike (``det < 1e-8 G_kk G_k+1k+1``: its 2x2 system is rounding along one
    direction) is left to its edges, which reach the same cost."""
    m = D.shape[1]
    _solve3(H, b, f)
    cost = c0 - (b[0] * f[0] + b[1] * f[1] + b[2] * f[2])
    outside = False
    for k in range(m):
        if F[q, k, 0] * f[0] + F[q, k, 1] * f[1] + F[q, k, 2] * f[2] < 0.0:
            outside = True
            break
    if outside:
        Gd, G01, g = work[0], work[1], work[2]
        for k in range(m):
            k1 = (k + 1) % m
            h0 = D[q, k, 0] * H[0, 0] + D[q, k, 1] * H[1, 0] + D[q, k, 2] * H[2, 0]
            h1 = D[q, k, 0] * H[0, 1] + D[q, k, 1] * H[1, 1] + D[q, k, 2] * H[2, 1]
            h2 = D[q, k, 0] * H[0, 2] + D[q, k, 1] * H[1, 2] + D[q, k, 2] * H[2, 2]
            Gd[k] = h0 * D[q, k, 0] + h1 * D[q, k, 1] + h2 * D[q, k, 2]
            G01[k] = h0 * D[q, k1, 0] + h1 * D[q, k1, 1] + h2 * D[q, k1, 2]
            g[k] = D[q, k, 0] * b[0] + D[q, k, 1] * b[1] + D[q, k, 2] * b[2]
        # an edge along which H is (numerically) zero moves no torque: its multiplier is 0
        # (its gain and curvature are rounding, their ratio would be a large spurious force)
        floor = 1e-12 * (H[0, 0] + H[1, 1] + H[2, 2]) + 1e-300
        # candidates within rounding of each other explain the residual alike (a Jacobian that
        # reaches one direction only: every edge gives the same cost): the least push is kept
        tie = 1e-9 * abs(c0) + 1e-300
        best = c0                                # the apex, f = 0
        kind, kb, l1b, l2b = 0, 0, 0.0, 0.0
        # edges: lambda_k = max(0, g_k / G_kk), cost c0 - lambda_k g_k
        ce, ke, se = math.inf, 0, 0.0
        for k in range(m):
            s = max(g[k], 0.0) / Gd[k] if Gd[k] > floor else 0.0
            c = c0 - s * g[k]
            if c < ce - tie or (c <= ce + tie and s < se):
                ce, ke, se = c, k, s
        if ce < best - tie:
            best, kind, kb, l1b = ce, 1, ke, se
        # facets: both multipliers >= 0
        cf, kf, l1f, l2f = math.inf, 0, 0.0, 0.0
        for k in range(m):
            k1 = (k + 1) % m
            a11, a22, a12 = Gd[k], Gd[k1], G01[k]
            det = a11 * a22 - a12 * a12
            if not (a11 > floor and a22 > floor and det > 1e-8 * a11 * a22):
                continue
            l1 = (a22 * g[k] - a12 * g[k1]) / det
            l2 = (a11 * g[k1] - a12 * g[k]) / det
            if l1 >= 0.0 and l2 >= 0.0:
                c = c0 - (l1 * g[k] + l2 * g[k1])
                if c < cf - tie or (c <= cf + tie and l1 + l2 < l1f + l2f):
                    cf, kf, l1f, l2f = c, k, l1, l2
        if cf < best - tie or (kind == 1 and cf <= best + tie and l1f + l2f < l1b):
            best, kind, kb, l1b, l2b = cf, 2, kf, l1f, l2f
        for i in range(3):
            if kind == 0:
                f[i] = 0.0
            elif kind == 1:
                f[i] = l1b * D[q, kb, i]
            else:
                f[i] = l1b * D[q, kb, i] + l2b * D[q, (kb + 1) % m, i]
        cost = best
    return max(cost, 0.0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def cone_lsq_many(H: np.ndarray, b: np.ndarray, c0: np.ndarray, D: np.ndarray,
                  F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover (jit)
    """:func:`~.localize.cone_lsq` over many problems: ``H`` (P, 3, 3), ``b`` (P, 3), ``c0``
    (P,), edges ``D`` and inward facet normals ``F`` (P, m, 3)."""
    P, m = D.shape[0], D.shape[1]
    f = np.empty((P, 3))
    cost = np.empty(P)
    work = np.empty((3, m))
    for p in range(P):
        cost[p] = _cone_one(H[p], b[p], c0[p], D, F, p, f[p], work)
    return f, cost


@numba.njit(cache=True, nogil=True, error_model="numpy")
def score_points(d: np.ndarray, idx: np.ndarray, slot: np.ndarray,  # noqa: PLR0913, PLR0915
                 R: np.ndarray, o: np.ndarray, Jl: np.ndarray, Ja: np.ndarray,
                 r: np.ndarray, sigma: np.ndarray, D: np.ndarray, F: np.ndarray,
                 T: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best push (P, 3) and cost (P,) in world axes, and the world point (P, 3), of points
    ``d`` (P, 3) in the frames of their joints ``slot`` (P,), surface indices ``idx`` (P,) into
    the cone edges ``D``, facet normals ``F`` (S, m, 3) and tangent rows ``T`` (S, 2, 3).

    ``R`` (J, 3, 3), ``o`` (J, 3), ``Jl``, ``Ja`` (J, 3, nv): the joints' rotations, origins
    and ``LOCAL_WORLD_ALIGNED`` Jacobians; ``r``, ``sigma`` (nv,): residual and uncertainty.

    With ``cell > 0`` each point stands for its cell of the surface sampling: the best shift
    ``delta`` along its tangent plane (``|delta| <= cell``) with the force re-solved, from the
    linearised normal equations of the shift (variable projection: the torque change that a
    change of force absorbs is projected out, the whole force's span where the force is inside
    its cone, its magnitude's only where the cone binds); the point and its cost are reported
    there."""
    P = d.shape[0]
    nJ, nv = R.shape[0], r.shape[0]
    m = D.shape[1]
    # per joint: the Jacobian rows in the joint's axes over sigma, and the blocks of the slide
    JL = np.empty((nJ, 3, nv))
    JA = np.empty((nJ, 3, nv))
    rw = np.empty(nv)
    for j in range(nv):
        rw[j] = r[j] / sigma[j]
    c0 = 0.0
    for j in range(nv):
        c0 += rw[j] * rw[j]
    LA = np.zeros((nJ, 3, 3))
    AA = np.zeros((nJ, 3, 3))
    BA = np.zeros((nJ, 3))
    for s in range(nJ):
        for i in range(3):
            for j in range(nv):
                al = 0.0
                aa = 0.0
                for k in range(3):
                    al += R[s, k, i] * Jl[s, k, j]
                    aa += R[s, k, i] * Ja[s, k, j]
                JL[s, i, j] = al / sigma[j]
                JA[s, i, j] = aa / sigma[j]
        for i in range(3):
            for k in range(3):
                la = 0.0
                ak = 0.0
                for j in range(nv):
                    la += JL[s, i, j] * JA[s, k, j]
                    ak += JA[s, i, j] * JA[s, k, j]
                LA[s, i, k] = la
                AA[s, i, k] = ak
            ba = 0.0
            for j in range(nv):
                ba += JA[s, i, j] * rw[j]
            BA[s, i] = ba
    fw = np.empty((P, 3))
    cost = np.empty(P)
    pw = np.empty((P, 3))
    A = np.empty((3, nv))
    H = np.empty((3, 3))
    b = np.empty(3)
    f = np.empty(3)
    work = np.empty((3, m))
    dd = np.empty(3)
    fxT = np.empty((2, 3))
    GA = np.empty((2, 3))
    X = np.empty(3)
    Jae = np.empty(3)
    H2 = np.empty((2, 2))
    for p in range(P):
        s = slot[p]
        q = idx[p]
        d0, d1, d2 = d[p, 0], d[p, 1], d[p, 2]
        # A = Jl - [d]x Ja, its normal equations H = A A^T, b = A r
        for j in range(nv):
            a0, a1, a2 = JA[s, 0, j], JA[s, 1, j], JA[s, 2, j]
            A[0, j] = JL[s, 0, j] + d2 * a1 - d1 * a2
            A[1, j] = JL[s, 1, j] - d2 * a0 + d0 * a2
            A[2, j] = JL[s, 2, j] + d1 * a0 - d0 * a1
        for i in range(3):
            bi = 0.0
            for j in range(nv):
                bi += A[i, j] * rw[j]
            b[i] = bi
            for k in range(i, 3):
                h = 0.0
                for j in range(nv):
                    h += A[i, j] * A[k, j]
                H[i, k] = h
                H[k, i] = h
        c = _cone_one(H, b, c0, D, F, q, f, work)
        dd[0], dd[1], dd[2] = d0, d1, d2
        if cell > 0.0:
            inside = True
            for k in range(m):
                if not F[q, k, 0] * f[0] + F[q, k, 1] * f[1] + F[q, k, 2] * f[2] > 0.0:
                    inside = False
                    break
            # the torque change of a shift along tangent t: -Ja^T [f]x t  (rows f x t)
            for a in range(2):
                t0, t1, t2 = T[q, a, 0], T[q, a, 1], T[q, a, 2]
                fxT[a, 0] = f[1] * t2 - f[2] * t1
                fxT[a, 1] = f[2] * t0 - f[0] * t2
                fxT[a, 2] = f[0] * t1 - f[1] * t0
            for a in range(2):
                for e in range(2):
                    acc = 0.0
                    for i in range(3):
                        for k in range(3):
                            acc += fxT[a, i] * AA[s, i, k] * fxT[e, k]
                    H2[a, e] = acc
            # Ja e = ba - LA^T f - AA (d x f)
            u0 = d1 * f[2] - d2 * f[1]
            u1 = d2 * f[0] - d0 * f[2]
            u2 = d0 * f[1] - d1 * f[0]
            for i in range(3):
                Jae[i] = (BA[s, i] - (LA[s, 0, i] * f[0] + LA[s, 1, i] * f[1]
                                      + LA[s, 2, i] * f[2])
                          - (AA[s, i, 0] * u0 + AA[s, i, 1] * u1 + AA[s, i, 2] * u2))
            b20 = -(fxT[0, 0] * Jae[0] + fxT[0, 1] * Jae[1] + fxT[0, 2] * Jae[2])
            b21 = -(fxT[1, 0] * Jae[0] + fxT[1, 1] * Jae[1] + fxT[1, 2] * Jae[2])
            # G A^T = -(f x T) (LA^T - ([d]x AA)^T): M[i, k] = LA[k, i] - (d x AA[:, i])_k
            for a in range(2):
                for k in range(3):
                    GA[a, k] = 0.0
                for i in range(3):
                    x0, x1, x2 = AA[s, 0, i], AA[s, 1, i], AA[s, 2, i]
                    m0 = LA[s, 0, i] - (d1 * x2 - d2 * x1)
                    m1 = LA[s, 1, i] - (d2 * x0 - d0 * x2)
                    m2 = LA[s, 2, i] - (d0 * x1 - d1 * x0)
                    GA[a, 0] -= fxT[a, i] * m0
                    GA[a, 1] -= fxT[a, i] * m1
                    GA[a, 2] -= fxT[a, i] * m2
            if inside:
                # the force re-solved in its span: H2 -= (G A^T) H^-1 (A G^T)
                for e in range(2):
                    _solve3(H, GA[e], X)
                    for a in range(2):
                        H2[a, e] -= GA[a, 0] * X[0] + GA[a, 1] * X[1] + GA[a, 2] * X[2]
            else:
                # the cone binds: only the force's magnitude is re-solved
                g0 = GA[0, 0] * f[0] + GA[0, 1] * f[1] + GA[0, 2] * f[2]
                g1 = GA[1, 0] * f[0] + GA[1, 1] * f[1] + GA[1, 2] * f[2]
                fHf = 0.0
                for i in range(3):
                    for k in range(3):
                        fHf += f[i] * H[i, k] * f[k]
                fHf = max(fHf, 1e-300)
                H2[0, 0] -= g0 * g0 / fHf
                H2[0, 1] -= g0 * g1 / fHf
                H2[1, 0] -= g1 * g0 / fHf
                H2[1, 1] -= g1 * g1 / fHf
            h00, h01, h11 = H2[0, 0], H2[0, 1], H2[1, 1]
            reg = 1e-9 * (abs(h00) + abs(h11)) + 1e-300
            h00 = max(h00, 0.0) + reg
            h11 = max(h11, 0.0) + reg
            det = max(h00 * h11 - h01 * h01, 1e-9 * h00 * h11 + 1e-300)
            e0 = (h11 * b20 - h01 * b21) / det
            e1 = (h00 * b21 - h01 * b20) / det
            if not math.isfinite(e0):
                e0 = 0.0
            if not math.isfinite(e1):
                e1 = 0.0
            n = math.hypot(e0, e1)
            scale = min(1.0, cell / max(n, 1e-300))
            e0 *= scale
            e1 *= scale
            quad = (e0 * (H2[0, 0] * e0 + H2[0, 1] * e1)
                    + e1 * (H2[1, 0] * e0 + H2[1, 1] * e1))
            c = max(c - 2.0 * (e0 * b20 + e1 * b21) + quad, 0.0)
            for i in range(3):
                dd[i] += e0 * T[q, 0, i] + e1 * T[q, 1, i]
        cost[p] = c
        for i in range(3):
            fw[p, i] = R[s, i, 0] * f[0] + R[s, i, 1] * f[1] + R[s, i, 2] * f[2]
            pw[p, i] = (R[s, i, 0] * dd[0] + R[s, i, 1] * dd[1] + R[s, i, 2] * dd[2]
                        + o[s, i])
    return fw, cost, pw


@numba.njit(cache=True, nogil=True, error_model="numpy")
def point_jacobians(dw: np.ndarray, slot: np.ndarray, Jl: np.ndarray,
                    Ja: np.ndarray) -> np.ndarray:  # pragma: no cover (jit)
    """Linear Jacobians (P, 3, nv) of points at world offsets ``dw`` (P, 3) from the origins of
    their joints ``slot`` (P,): ``J_p = J_lin - [dw]x J_ang`` with the joints'
    ``LOCAL_WORLD_ALIGNED`` rows ``Jl``, ``Ja`` (J, 3, nv) (world axes, 1/s per rad/s)."""
    P, nv = dw.shape[0], Jl.shape[2]
    out = np.empty((P, 3, nv))
    for p in range(P):
        s = slot[p]
        d0, d1, d2 = dw[p, 0], dw[p, 1], dw[p, 2]
        for j in range(nv):
            a0, a1, a2 = Ja[s, 0, j], Ja[s, 1, j], Ja[s, 2, j]
            out[p, 0, j] = Jl[s, 0, j] - (d1 * a2 - d2 * a1)
            out[p, 1, j] = Jl[s, 1, j] - (d2 * a0 - d0 * a2)
            out[p, 2, j] = Jl[s, 2, j] - (d0 * a1 - d1 * a0)
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def points_near_line(points: np.ndarray, normals: np.ndarray,  # noqa: PLR0913
                     start: np.ndarray, order: np.ndarray, links: np.ndarray,
                     pl: np.ndarray, ul: np.ndarray, off_max: float, along_min: float,
                     inward_min: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """Surface points of ``links`` near a line: within ``off_max`` of it, farther than
    ``along_min`` along it from its origin, with the inward normal within the cone
    ``-n . u >= inward_min``. The line is ``pl[li] + s ul[li]`` in link ``li``'s joint frame;
    the points of link ``li`` are ``order[start[li]:start[li + 1]]`` (ascending).

    Returns the indices (link by link, in the order of ``links``) and their ``s``."""
    n_max = 0
    for li in links:
        n_max += start[li + 1] - start[li]
    out = np.empty(n_max, np.int64)
    along = np.empty(n_max)
    n = 0
    off2_max = off_max * off_max
    for li in links:
        p0, p1, p2 = pl[li, 0], pl[li, 1], pl[li, 2]
        u0, u1, u2 = ul[li, 0], ul[li, 1], ul[li, 2]
        for t in range(start[li], start[li + 1]):
            i = order[t]
            r0, r1, r2 = points[i, 0] - p0, points[i, 1] - p1, points[i, 2] - p2
            a = r0 * u0 + r1 * u1 + r2 * u2
            if (r0 * r0 + r1 * r1 + r2 * r2 - a * a < off2_max and abs(a) > along_min
                    and -(normals[i, 0] * u0 + normals[i, 1] * u1 + normals[i, 2] * u2)
                    >= inward_min):
                out[n] = i
                along[n] = a
                n += 1
    return out[:n], along[:n]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def greedy_representatives(X: np.ndarray, radius: float) -> np.ndarray:  # pragma: no cover
    """Indices of the rows of ``X`` (n, 3), taken in order, each farther than ``radius`` from
    every one taken before it (one representative per cluster, the first of each)."""
    keep = np.empty(X.shape[0], np.int64)
    k = 0
    r2 = radius * radius
    for i in range(X.shape[0]):
        far = True
        for j in range(k):
            y = keep[j]
            d0, d1, d2 = X[i, 0] - X[y, 0], X[i, 1] - X[y, 1], X[i, 2] - X[y, 2]
            if not d0 * d0 + d1 * d1 + d2 * d2 > r2:
                far = False
                break
        if far:
            keep[k] = i
            k += 1
    return keep[:k]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def wrench_misfits(J: np.ndarray, r: np.ndarray, B: np.ndarray,
                   rcond: float) -> np.ndarray:  # pragma: no cover (jit)
    """``max_j |b - A w|_j`` for the least-squares wrench ``w`` of each hypothesis, where
    ``A = J^T / B`` (nv, 6) and ``b = r / B`` (the link isolation's misfit, :mod:`.isolate`).

    ``J`` (n, 6, nv), ``r`` and ``B`` (n, nv). A Householder QR with column pivoting: the
    columns whose remaining norm falls under ``rcond`` times the first pivot's count as none
    (a wrench direction the link's joints cannot feel), and the misfit is the largest entry
    of the residual, the part of ``b`` outside the span of the others."""
    n, m, nv = J.shape
    out = np.empty(n)
    R = np.empty((nv, m))
    V = np.zeros((m, nv))
    c = np.empty(nv)
    for s in range(n):
        for i in range(nv):
            w = 1.0 / B[s, i]
            c[i] = r[s, i] * w
            for k in range(m):
                R[i, k] = J[s, k, i] * w
        rank = 0
        first = 0.0
        for k in range(min(nv, m)):
            # the column of largest remaining norm first
            p, best = k, -1.0
            for j in range(k, m):
                acc = 0.0
                for i in range(k, nv):
                    acc += R[i, j] * R[i, j]
                if acc > best:
                    p, best = j, acc
            if p != k:
                for i in range(nv):
                    R[i, k], R[i, p] = R[i, p], R[i, k]
            alpha = math.sqrt(best)
            if k == 0:
                first = alpha
            if not alpha > rcond * first:
                break
            # the reflector v that maps R[k:, k] onto -sign(R[k, k]) alpha e_k
            s_k = -alpha if R[k, k] >= 0.0 else alpha
            vn = 0.0
            for i in range(nv):
                V[k, i] = R[i, k] if i >= k else 0.0
            V[k, k] -= s_k
            for i in range(k, nv):
                vn += V[k, i] * V[k, i]
            rank = k + 1
            if vn == 0.0:
                continue
            for j in range(k, m):
                d = 0.0
                for i in range(k, nv):
                    d += V[k, i] * R[i, j]
                d *= 2.0 / vn
                for i in range(k, nv):
                    R[i, j] -= d * V[k, i]
            d = 0.0
            for i in range(k, nv):
                d += V[k, i] * c[i]
            d *= 2.0 / vn
            for i in range(k, nv):
                c[i] -= d * V[k, i]
        # c = Q^T b: drop its part in the span, map the rest back
        for i in range(rank):
            c[i] = 0.0
        for k in range(rank - 1, -1, -1):
            vn = 0.0
            d = 0.0
            for i in range(k, nv):
                vn += V[k, i] * V[k, i]
                d += V[k, i] * c[i]
            if vn == 0.0:
                continue
            d *= 2.0 / vn
            for i in range(k, nv):
                c[i] -= d * V[k, i]
        mx = 0.0
        for i in range(nv):
            mx = max(mx, abs(c[i]))
        out[s] = mx
    return out
