"""Surface points with outward normals from a robot's URDF collision geometry (docs/contact.md).

Points hidden inside other bodies are dropped (docs/contact.md lists the rules); a link left
without points is left out. Points are stored in their parent *joint*'s frame and reported in
their *link*'s (the Pinocchio body frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.model.joints import limited_coordinates

if TYPE_CHECKING:
    import coal

    from forceobs.model.robot import Robot

#: Default spacing of the sampled surface points in m.
DEFAULT_SPACING = 0.005
#: A point whose face is covered within this distance along its normal by another body (two
#: caps touching at a joint) is hidden too, in m.
COVER = 1e-3


@dataclass
class Surface:
    """Sampled collision surface of some links of a robot.

    Attributes:
        names: Link (body frame) names; ``link[i]`` indexes into it.
        frames: Pinocchio frame id of each link, shape (L,).
        joints: Parent joint id of each link, shape (L,).
        link: Link index of each point, shape (S,).
        points: Points in m in their parent joint's frame, shape (S, 3).
        normals: Outward unit normals in the parent joint's frame, shape (S, 3).
        spacing: Nominal spacing of the points in m.
    """

    names: list[str]
    frames: np.ndarray
    joints: np.ndarray
    link: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    spacing: float

    def __len__(self) -> int:
        return len(self.points)

    def link_index(self, name: str) -> int:
        """Index of a link by name.

        Raises:
            InvalidParameter: Not one of :attr:`names`.
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise InvalidParameter("link", name, "not a link with collision geometry here; use "
                                   "one of " + ", ".join(self.names)) from None

    def in_link_frame(self, model: pin.Model, idx: np.ndarray | int,
                      points: np.ndarray | None = None) -> np.ndarray:
        """Points ``idx`` (or given joint-frame ``points`` of those links) in their link frames."""
        idx = np.atleast_1d(np.asarray(idx, int))
        pts = self.points[idx] if points is None else np.atleast_2d(points)
        out = np.empty_like(pts, dtype=float)
        for li in np.unique(self.link[idx]):
            sel = self.link[idx] == li
            jMb = model.frames[int(self.frames[li])].placement
            out[sel] = (pts[sel] - jMb.translation) @ jMb.rotation
        return out

    def to_joint_frame(self, model: pin.Model, link: int, point_link: np.ndarray
                       ) -> np.ndarray:
        """A point (3,) given in link ``link``'s frame, in its parent joint's frame."""
        jMb = model.frames[int(self.frames[link])].placement
        return jMb.rotation @ np.asarray(point_link, float) + jMb.translation

    def world(self, data: pin.Data, idx: np.ndarray | None = None) -> tuple[np.ndarray,
                                                                              np.ndarray]:
        """World positions and normals of points ``idx`` (all by default) from ``data.oMi``
        (after ``pinocchio.forwardKinematics``)."""
        idx = np.arange(len(self.points)) if idx is None else np.atleast_1d(idx)
        pos = np.empty((len(idx), 3))
        nrm = np.empty((len(idx), 3))
        for li in np.unique(self.link[idx]):
            sel = self.link[idx] == li
            oMi = data.oMi[int(self.joints[li])]
            pos[sel] = self.points[idx[sel]] @ oMi.rotation.T + oMi.translation
            nrm[sel] = self.normals[idx[sel]] @ oMi.rotation.T
        return pos, nrm

    def subset(self, keep: np.ndarray) -> Surface:
        """The points where ``keep`` (bool (S,) or indices) holds, same links."""
        return Surface(list(self.names), self.frames.copy(), self.joints.copy(),
                       self.link[keep], self.points[keep], self.normals[keep], self.spacing)


def surface_from_robot(robot: Robot, links: list[str] | None = None, *,
                       spacing: float = DEFAULT_SPACING, seed: int = 0,
                       geometry: pin.GeometryModel | None = None,
                       q_ref: np.ndarray | None = None) -> Surface:
    """Sample the collision surface of ``links`` (default: every link with collision geometry).

    Args:
        links: Link (body frame) names, e.g. ``["panda_link5", "panda_link6"]``.
        spacing: Mean spacing of the points in m (one point per ``spacing**2`` of area).
        geometry: A collision ``GeometryModel`` to use instead of the URDF's.
        q_ref: Posture at which faces touching another link's body are dropped (default neutral).

    Raises:
        InvalidParameter: A bad spacing, a link without collision geometry, or an unknown shape.
    """
    if not (isinstance(spacing, (int, float)) and np.isfinite(spacing) and spacing > 0):
        raise InvalidParameter("spacing", spacing, "must be a distance > 0 m, e.g. 0.005")
    model = robot.model
    geom = robot.collision_model() if geometry is None else geometry
    objects: dict[str, list[pin.GeometryObject]] = {}
    for obj in geom.geometryObjects:
        fname = model.frames[obj.parentFrame].name if obj.parentFrame < model.nframes else ""
        if obj.parentJoint == 0:
            continue  # fixed to the world: the base never feels a push through the joints
        objects.setdefault(fname, []).append(obj)
    if not objects:
        raise InvalidParameter("robot", robot.name, "has no collision geometry on moving links; "
                               "add <collision> elements to its URDF")
    if links is None:
        names = list(objects)
    else:
        names = [str(n) for n in links]
        for name in names:
            if name not in objects:
                raise InvalidParameter("links", name, "no collision geometry on this link; use "
                                       "some of " + ", ".join(objects))
    rng = np.random.default_rng(seed)
    frames, joints, L, P, N = [], [], [], [], []
    by_joint: dict[int, list[pin.GeometryObject]] = {}
    for objs in objects.values():
        for obj in objs:
            by_joint.setdefault(int(obj.parentJoint), []).append(obj)
    for li, name in enumerate(names):
        objs = objects[name]
        frames.append(int(objs[0].parentFrame))
        joints.append(int(objs[0].parentJoint))
        for obj in objs:
            p, n = _sample_object(obj, spacing, rng)
            p = p @ obj.placement.rotation.T + obj.placement.translation
            n = n @ obj.placement.rotation.T
            others = [o for o in by_joint[int(obj.parentJoint)] if o is not obj]
            keep = np.ones(len(p), bool)
            lift = p + COVER * n                  # just outside the face, along its normal
            for o in others:
                keep &= ~(_inside(o, p, margin=1e-4) | _inside(o, lift, margin=0.0))
            P.append(p[keep])
            N.append(n[keep])
            L.append(np.full(int(keep.sum()), li))
    pts = np.concatenate(P) if P else np.zeros((0, 3))
    lnk = np.concatenate(L) if L else np.zeros(0, int)
    nrm = np.concatenate(N) if N else np.zeros((0, 3))
    # drop points inside a neighbouring joint's bodies (parent or child) at every angle of the
    # joint between them (a link turning inside its neighbour's shell, the overlap at a joint):
    # nothing can touch them at any posture; a point inside another body at some postures only
    # is exposed at others and kept. And faces another joint's body covers within COVER at the
    # reference posture (caps touching at a joint: the gap a bend opens there is a seam)
    data = model.createData()
    pin.forwardKinematics(model, data, robot.neutral() if q_ref is None
                          else np.asarray(q_ref, float))
    keep = np.ones(len(pts), bool)
    for li, j in enumerate(joints):
        sel = np.flatnonzero(lnk == li)
        for obj in geom.geometryObjects:
            jo = int(obj.parentJoint)
            if jo == j:
                continue
            M = data.oMi[jo].actInv(data.oMi[j])
            x = pts[sel] @ M.rotation.T + M.translation
            lift = (pts[sel] + COVER * nrm[sel]) @ M.rotation.T + M.translation
            keep[sel] &= ~(_inside(obj, lift, margin=0.0) & ~_inside(obj, x, margin=COVER))
            if jo == model.parents[j] or model.parents[jo] == j:
                i = sel[keep[sel]]
                keep[i] = ~_hidden_over_range(model, obj, j, jo, pts[i], nrm[i])
    pts, nrm, lnk = pts[keep], nrm[keep], lnk[keep]
    # links left without a point: covered by their neighbours, nothing can touch them
    counts = np.bincount(lnk, minlength=len(names))
    empty = [names[i] for i in np.flatnonzero(counts == 0)]
    if empty and links is not None:
        raise InvalidParameter("links", ", ".join(empty), "their collision surface lies inside "
                               "other links' bodies (nothing can touch it); leave them out")
    if empty:
        used = np.flatnonzero(counts > 0)
        remap = np.full(len(names), -1)
        remap[used] = np.arange(len(used))
        names = [names[i] for i in used]
        frames = [frames[i] for i in used]
        joints = [joints[i] for i in used]
        lnk = remap[lnk]
    if len(pts) == 0:
        raise InvalidParameter("spacing", spacing, "no surface point was sampled; use a "
                               "smaller spacing")
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return Surface(names, np.array(frames), np.array(joints), lnk, pts, nrm, float(spacing))


#: Angles sampled over a joint's range (10 degrees apart on a full turn) to find the points its
#: neighbour always covers.
RANGE_SAMPLES = 37


def _hidden_over_range(model: pin.Model, obj: pin.GeometryObject, j: int, jo: int,
                       pts: np.ndarray, nrm: np.ndarray) -> np.ndarray:
    """Which points (joint ``j``'s frame) lie inside ``obj`` (on the adjacent joint ``jo``), or
    have their face covered by it within :data:`COVER`, at every sampled angle of the joint
    between the two (its position range; a full turn when unbounded). A joint of more than one
    coordinate between them: none (its range is not sampled)."""
    c = j if jo == model.parents[j] else jo          # the joint whose angle moves one in the other
    jm = model.joints[c]
    if jm.nq != 1 or jm.nv != 1:
        return np.zeros(len(pts), bool)
    iq = jm.idx_q
    lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
    if not (limited_coordinates(model)[iq] and hi > lo) or hi - lo > 2 * np.pi:
        lo, hi = -np.pi, np.pi
    data = model.createData()
    q = pin.neutral(model)
    hidden = np.ones(len(pts), bool)
    lift = pts + COVER * nrm
    for a in np.linspace(lo, hi, RANGE_SAMPLES):
        q[iq] = a
        pin.forwardKinematics(model, data, q)
        M = data.oMi[jo].actInv(data.oMi[j])
        i = np.flatnonzero(hidden)
        if len(i) == 0:
            break
        x = pts[i] @ M.rotation.T + M.translation
        y = lift[i] @ M.rotation.T + M.translation
        hidden[i] = _inside(obj, x, margin=1e-4) | _inside(obj, y, margin=0.0)
    return hidden


# ---------------------------------------------------------------------- shapes
def _sample_object(obj: pin.GeometryObject, spacing: float, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on one shape, in the shape's own frame."""
    import coal

    g = obj.geometry
    if isinstance(g, coal.BVHModelBase):
        V = np.array(g.vertices(), float)
        T = np.array([[t[0], t[1], t[2]] for t in (g.tri_indices(i) for i in range(g.num_tris))])
        return _sample_mesh(V, T, spacing, rng)
    if isinstance(g, coal.Box):
        return _sample_box(np.asarray(g.halfSide, float), spacing, rng)
    if isinstance(g, coal.Sphere):
        return _sample_capsule(float(g.radius), 0.0, spacing, rng)
    if isinstance(g, coal.Capsule):
        return _sample_capsule(float(g.radius), float(g.halfLength), spacing, rng)
    if isinstance(g, coal.Cylinder):
        return _sample_cylinder(float(g.radius), float(g.halfLength), spacing, rng)
    raise InvalidParameter("geometry", f"{obj.name} ({type(g).__name__})",
                           "shape not supported for surface sampling; use a box, cylinder, "
                           "sphere, capsule or triangle mesh")


def _count(area: float, spacing: float) -> int:
    from forceobs.limits import check_bytes

    n = area / spacing ** 2
    # each point: position, normal, link and the filters' work arrays, about 16 floats
    check_bytes("spacing", spacing, n * 16 * 8, f"{n:.3g} surface points x 16 values x 8 B",
                "raise --spacing (0.005 m)")
    return max(1, int(np.ceil(n)))


def _sample_mesh(V: np.ndarray, T: np.ndarray, spacing: float, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    cross = np.cross(b - a, c - a)
    area2 = np.linalg.norm(cross, axis=1)
    ok = area2 > 1e-14
    a, b, c, cross, area2 = a[ok], b[ok], c[ok], cross[ok], area2[ok]
    normal = cross / area2[:, None]
    centre = V.mean(axis=0)
    flip = np.einsum("ij,ij->i", normal, (a + b + c) / 3.0 - centre) < 0
    normal[flip] *= -1
    n = _count(0.5 * area2.sum(), spacing)
    tri = rng.choice(len(a), size=n, p=area2 / area2.sum())
    u, v = rng.random(n), rng.random(n)
    over = u + v > 1
    u[over], v[over] = 1 - u[over], 1 - v[over]
    pts = a[tri] + u[:, None] * (b[tri] - a[tri]) + v[:, None] * (c[tri] - a[tri])
    return pts, normal[tri]


def _sample_box(h: np.ndarray, spacing: float, rng: np.random.Generator
                ) -> tuple[np.ndarray, np.ndarray]:
    areas = np.array([4 * h[1] * h[2], 4 * h[0] * h[2], 4 * h[0] * h[1]] * 2)
    n = _count(areas.sum(), spacing)
    face = rng.choice(6, size=n, p=areas / areas.sum())
    pts = (rng.random((n, 3)) * 2 - 1) * h
    axis, sign = face % 3, np.where(face < 3, 1.0, -1.0)
    pts[np.arange(n), axis] = sign * h[axis]
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), axis] = sign
    return pts, nrm


def _sample_cylinder(r: float, hl: float, spacing: float, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    side, cap = 2 * np.pi * r * 2 * hl, np.pi * r * r
    n = _count(side + 2 * cap, spacing)
    kind = rng.choice(3, size=n, p=np.array([side, cap, cap]) / (side + 2 * cap))
    th = rng.random(n) * 2 * np.pi
    rad = np.where(kind == 0, r, r * np.sqrt(rng.random(n)))
    z = np.where(kind == 0, (rng.random(n) * 2 - 1) * hl, np.where(kind == 1, hl, -hl))
    pts = np.column_stack([rad * np.cos(th), rad * np.sin(th), z])
    nrm = np.where((kind == 0)[:, None], np.column_stack([np.cos(th), np.sin(th), 0 * th]),
                   np.column_stack([0 * th, 0 * th, np.where(kind == 1, 1.0, -1.0)]))
    return pts, nrm


def _sample_capsule(r: float, hl: float, spacing: float, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray]:
    side, ball = 2 * np.pi * r * 2 * hl, 4 * np.pi * r * r
    n = _count(side + ball, spacing)
    on_side = rng.random(n) < side / (side + ball)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    th = rng.random(n) * 2 * np.pi
    d[on_side] = np.column_stack([np.cos(th), np.sin(th), np.zeros(n)])[on_side]
    z = np.where(on_side, (rng.random(n) * 2 - 1) * hl, np.sign(d[:, 2]) * hl)
    pts = r * d
    pts[:, 2] += z
    return pts, d


def _inside(obj: pin.GeometryObject, pts: np.ndarray, margin: float) -> np.ndarray:
    """Which points (joint frame) lie strictly inside ``obj`` (by more than ``margin``)."""
    import coal

    x = (pts - obj.placement.translation) @ obj.placement.rotation
    g = obj.geometry
    if isinstance(g, coal.Box):
        return (np.abs(x) < np.asarray(g.halfSide) - margin).all(axis=1)
    if isinstance(g, coal.Sphere):
        return np.linalg.norm(x, axis=1) < g.radius - margin
    if isinstance(g, coal.Capsule):
        z = np.clip(x[:, 2], -g.halfLength, g.halfLength)
        return np.linalg.norm(x - np.column_stack([0 * z, 0 * z, z]), axis=1) < g.radius - margin
    if isinstance(g, coal.Cylinder):
        return (np.hypot(x[:, 0], x[:, 1]) < g.radius - margin) & \
            (np.abs(x[:, 2]) < g.halfLength - margin)
    if isinstance(g, coal.BVHModelBase):   # convex hull of the mesh's vertices
        nrm, off, lo, hi = _hull_planes(g)
        inside = ((x > lo + margin) & (x < hi - margin)).all(axis=1)    # bounding box first
        if inside.any():
            inside[inside] = (x[inside] @ nrm.T - off < -margin).all(axis=1)
        return inside
    return np.zeros(len(pts), bool)


#: Per mesh id: the mesh (to tell a reused id apart), normals, offsets, box low and high corners.
_HULLS: dict[int, tuple[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def _hull_planes(g: coal.BVHModelBase) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Outward unit normals (T, 3), offsets (T,) of a convex mesh's faces and its bounding box
    (cached per mesh)."""
    hit = _HULLS.get(id(g))
    if hit is not None and hit[0] is g:
        return hit[1:]
    V = np.array(g.vertices(), float)
    T = np.array([[t[0], t[1], t[2]] for t in (g.tri_indices(i) for i in range(g.num_tris))])
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    nrm = np.cross(b - a, c - a)
    ln = np.linalg.norm(nrm, axis=1)
    ok = ln > 1e-14
    a, nrm = a[ok], nrm[ok] / ln[ok, None]
    flip = np.einsum("ij,ij->i", nrm, a - V.mean(axis=0)) < 0
    nrm[flip] *= -1
    off = np.einsum("ij,ij->i", nrm, a)
    _HULLS[id(g)] = (g, nrm, off, V.min(axis=0), V.max(axis=0))
    return nrm, off, V.min(axis=0), V.max(axis=0)
