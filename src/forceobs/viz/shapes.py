"""Scene primitives in world coordinates (m): arrows, a table, trails, points, spheres, lines.

Meshcat draws in a Z-up world. Arrows are built along their local +Y axis (three.js cylinders are
Y-aligned) as a group ``<path>`` with children ``shaft`` and ``head``; :func:`arrow_pose` gives
the transforms that make one point from ``origin`` along ``vector``.
"""

from __future__ import annotations

from dataclasses import dataclass

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forceobs.viz.colors import rgb01

HEAD_FRACTION = 0.25  # head length as a fraction of the arrow, capped by HEAD_MAX
HEAD_MAX = 0.06  # m
TINY = 1e-6  # scale that hides a part without a zero-determinant matrix


def material(color: int, opacity: float = 1.0) -> mg.MeshPhongMaterial:
    """Phong material of a 24-bit colour, transparent when ``opacity < 1``."""
    mat = mg.MeshPhongMaterial(color=int(color))
    if opacity < 1.0:
        mat.transparent = True
        mat.opacity = float(opacity)
    return mat


def rotation_y_to(direction: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) that turns the local +Y axis onto ``direction`` (any length > 0):
    the shortest such rotation (``pinocchio.Quaternion.FromTwoVectors``)."""
    d = np.asarray(direction, float)
    if np.linalg.norm(d) < 1e-12:
        return np.eye(3)
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), d).matrix()


def homogeneous(rotation: ArrayLike | None = None, translation: ArrayLike | None = None,
                scale: ArrayLike | None = None) -> np.ndarray:
    """4x4 matrix ``[R diag(s), p; 0, 1]``."""
    T = np.eye(4)
    R = np.eye(3) if rotation is None else np.asarray(rotation, float)
    if scale is not None:
        R = R @ np.diag(np.broadcast_to(np.asarray(scale, float), (3,)))
    T[:3, :3] = R
    if translation is not None:
        T[:3, 3] = np.asarray(translation, float)
    return T


def set_arrow(vis: meshcat.Visualizer, color: int, radius: float = 0.008,
              opacity: float = 1.0) -> None:
    """Create an arrow group at ``vis``: unit-length shaft and head, both along +Y.

    The shaft is a unit cylinder, the head a unit cone, both centred on their origin
    (y from -0.5 to 0.5, tip of the cone at +0.5); :func:`arrow_pose` scales and places them.
    """
    shaft = mg.Cylinder(1.0, radius)
    head = mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=2.5 * radius)
    vis["shaft"].set_object(shaft, material(color, opacity))
    vis["head"].set_object(head, material(color, opacity))
    set_arrow_pose(vis, np.zeros(3), np.zeros(3))


@dataclass
class ArrowPose:
    """Transforms of an arrow's group and parts (see :func:`arrow_pose`)."""

    group: np.ndarray
    shaft_position: np.ndarray
    shaft_scale: np.ndarray
    head_position: np.ndarray
    head_scale: np.ndarray


def arrow_pose(origin: np.ndarray, vector: np.ndarray, min_length: float = 1e-4) -> ArrowPose:
    """Poses that draw an arrow from ``origin`` (m, world) along ``vector`` (m, world).

    An arrow shorter than ``min_length`` is shrunk to nothing (hidden).
    """
    L = float(np.linalg.norm(vector))
    group = homogeneous(rotation_y_to(vector), origin)
    if L < min_length:
        tiny = np.full(3, TINY)
        return ArrowPose(group, np.zeros(3), tiny, np.zeros(3), tiny)
    h = min(HEAD_FRACTION * L, HEAD_MAX)
    s = L - h
    # cylinders are centred on their origin: shift by half their length
    return ArrowPose(group, np.array([0.0, s / 2, 0.0]), np.array([1.0, s, 1.0]),
                     np.array([0.0, s + h / 2, 0.0]), np.array([1.0, h, 1.0]))


def set_arrow_pose(vis: meshcat.Visualizer, origin: np.ndarray, vector: np.ndarray) -> None:
    """Place an arrow made by :func:`set_arrow` (a single, static pose)."""
    p = arrow_pose(origin, vector)
    vis.set_transform(p.group)
    vis["shaft"].set_transform(homogeneous(None, p.shaft_position, p.shaft_scale))
    vis["head"].set_transform(homogeneous(None, p.head_position, p.head_scale))


def set_table(vis: meshcat.Visualizer, origin: ArrayLike, rotation: ArrayLike,
              size: ArrayLike, thickness: float = 0.02, color: int = 0,
              opacity: float = 0.6) -> None:
    """A box whose top face is the table surface.

    Args:
        origin: Centre of the surface in m, world.
        rotation: 3x3, columns = table axes in world; z is the surface normal.
        size: ``[lx, ly]`` of the surface in m.
    """
    from forceobs.viz.colors import TABLE

    R = np.asarray(rotation, float).reshape(3, 3)
    o = np.asarray(origin, float).reshape(3)
    lx, ly = (float(v) for v in np.asarray(size, float).reshape(2))
    vis.set_object(mg.Box([lx, ly, thickness]), material(color or TABLE, opacity))
    vis.set_transform(homogeneous(R, o - R[:, 2] * thickness / 2))


def colored_points(points: np.ndarray, colors: np.ndarray, size: float = 0.008) -> mg.Points:
    """A point cloud object: ``points (N, 3)`` m, ``colors (N, 3)`` in [0, 1]; size in m."""
    geom = mg.PointsGeometry(np.asarray(points, np.float32).T,
                             color=np.asarray(colors, np.float32).T)
    return mg.Points(geom, mg.PointsMaterial(size=size, color=0xFFFFFF))


def polyline(points: np.ndarray, colors: np.ndarray | None = None,
             color: int = 0x000000) -> mg.Line:
    """A line through ``points (N, 3)``; per-vertex ``colors (N, 3)`` or one colour."""
    P = np.asarray(points, np.float32).T
    if colors is not None:
        return mg.Line(mg.PointsGeometry(P, color=np.asarray(colors, np.float32).T),
                       mg.LineBasicMaterial(vertexColors=True))
    return mg.Line(mg.PointsGeometry(P), mg.LineBasicMaterial(color=int(color)))


def segments(starts: np.ndarray, ends: np.ndarray, color: int) -> mg.LineSegments:
    """Line segments ``starts[i] -> ends[i]`` (m, world), one colour."""
    P = np.empty((2 * len(starts), 3), np.float32)
    P[0::2] = starts
    P[1::2] = ends
    return mg.LineSegments(mg.PointsGeometry(P.T), mg.LineBasicMaterial(color=int(color)))


def state_colors(flags: np.ndarray, on: int, off: int) -> np.ndarray:
    """Per-sample RGB (N, 3) in [0, 1]: ``on`` where ``flags`` is true, ``off`` elsewhere."""
    f = np.asarray(flags, bool)
    out = np.empty((len(f), 3))
    out[f] = rgb01(on)
    out[~f] = rgb01(off)
    return out


def set_sphere(vis: meshcat.Visualizer, center: ArrayLike, radius: float, color: int,
               opacity: float = 1.0) -> None:
    """A sphere (m, world)."""
    vis.set_object(mg.Sphere(float(radius)), material(color, opacity))
    vis.set_transform(homogeneous(None, center))


def set_cylinder_between(vis: meshcat.Visualizer, a: ArrayLike, b: ArrayLike, radius: float,
                         color: int, opacity: float = 1.0) -> None:
    """A cylinder from point ``a`` to point ``b`` (m, world)."""
    pa = np.asarray(a, float)
    pb = np.asarray(b, float)
    L = max(float(np.linalg.norm(pb - pa)), 1e-6)
    vis.set_object(mg.Cylinder(L, radius), material(color, opacity))
    vis.set_transform(homogeneous(rotation_y_to(pb - pa), (pa + pb) / 2))


def stand_in_visuals(model: pin.Model, visual: pin.GeometryModel,
                     only: set[str] | None = None
                     ) -> tuple[list[pin.GeometryObject], list[str]]:
    """Capsules for the moving bodies that carry mass but have no visual geometry (a URDF
    whose meshes are missing): one from each such joint to each of its child joints, and a
    sphere at the body's centre of mass where it has no child. Sized by the body's mass.

    ``only``: stand in only for bodies with one of these links (``None``: any body).

    Returns the geometry objects (on the bodies' joints, placements in the joint frame) and the
    names of the links they stand in for.
    """
    import coal

    drawn = {g.parentJoint for g in visual.geometryObjects}
    objects: list[pin.GeometryObject] = []
    names: list[str] = []
    for j in range(1, model.njoints):
        mass = float(model.inertias[j].mass)
        body = [f.name for f in model.frames
                if f.type == pin.FrameType.BODY and f.parentJoint == j]
        if j in drawn or mass <= 0.0 or (only is not None and not set(body) & only):
            continue
        radius = float(np.clip(0.03 * mass ** (1.0 / 3.0), 0.015, 0.07))
        ends = [np.asarray(model.jointPlacements[c].translation)
                for c in range(j + 1, model.njoints) if model.parents[c] == j]
        ends = [e for e in ends if np.linalg.norm(e) > 2.0 * radius] or [
            2.0 * np.asarray(model.inertias[j].lever)]
        for k, end in enumerate(ends):
            length = float(np.linalg.norm(end))
            if length < 1e-6:  # the mass sits on the joint axis: a sphere
                geom, place = coal.Sphere(radius), pin.SE3.Identity()
            else:
                rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), end).matrix()
                geom, place = coal.Capsule(radius, length), pin.SE3(rot, 0.5 * end)
            obj = pin.GeometryObject(f"stand_in_{model.names[j]}_{k}", j, place, geom)
            obj.meshColor = np.array([0.62, 0.64, 0.68, 1.0])
            objects.append(obj)
        names.append(body[0] if body else model.names[j])
    return objects, names
