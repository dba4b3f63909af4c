"""Clearance of a joint trajectory: distances to a floor plane and between the robot's links.

Collision geometry with meshes as convex hulls (conservative), self-collision pairs from an SRDF
beside the URDF (``../srdf/<name>.srdf`` or ``<name>.srdf``) or all but same/adjacent joints; the
floor is ``z < floor`` in world axes (0: the base's mounting plane). Distances are signed
(negative: penetration). docs/friction.md ("Excitation").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


def find_srdf(urdf: Path) -> Path | None:
    """The SRDF that goes with a URDF, by the usual package layout, or ``None``."""
    urdf = Path(urdf)
    for cand in (urdf.parent.parent / "srdf" / f"{urdf.stem}.srdf",
                 urdf.with_suffix(".srdf")):
        if cand.is_file():
            return cand
    return None


@dataclass
class ClearanceReport:
    """Smallest distances over a trajectory.

    Attributes:
        self_min: Smallest signed distance between two checked links in m (inf without pairs).
        self_pair: The two geometry names of that pair.
        floor_min: Smallest signed distance of a link to the floor in m.
        floor_geometry: The geometry that came closest.
        self_time: Sample index of ``self_min``; ``floor_time`` of ``floor_min``.
    """

    self_min: float
    self_pair: tuple[str, str]
    self_time: int
    floor_min: float
    floor_geometry: str
    floor_time: int


class Clearance:
    """Signed distances of a robot configuration to the floor and between its links.

    Args:
        robot: The robot (its URDF's collision geometry, locked joints as in its model).
        floor: Height of the floor plane in m, world z (the base plane is 0).
        srdf: SRDF with the disabled self-collision pairs (default: found next to the URDF).
        self_pairs: Check the links against each other.
        with_floor: Check the links against the floor.
    """

    def __init__(self, robot: Robot, floor: float = 0.0, srdf: str | Path | None = None, *,
                 self_pairs: bool = True, with_floor: bool = True) -> None:
        import coal

        if not np.isfinite(floor):
            raise InvalidParameter("floor", floor, "give the floor height in m (0: base plane)")
        self.robot = robot
        if robot.urdf_path is None:                 # Robot.from_model: the geometry given
            geom = robot.collision_model()
        else:
            full = pin.buildModelFromUrdf(str(robot.urdf_path))
            geom = pin.buildGeomFromUrdf(full, str(robot.urdf_path), pin.GeometryType.COLLISION,
                                         package_dirs=[str(p) for p in robot.package_dirs])
            if robot.locked:
                ids = [full.getJointId(n) for n in robot.locked]
                _, geom = pin.buildReducedModel(full, geom, ids, pin.neutral(full))
        self.model = robot.model
        for g in geom.geometryObjects:
            if isinstance(g.geometry, coal.BVHModelBase):
                g.geometry.buildConvexRepresentation(False)
                g.geometry = g.geometry.convex
        self.n_links = geom.ngeoms
        if self.n_links and self_pairs:
            geom.addAllCollisionPairs()
            self.srdf = Path(srdf) if srdf is not None else (
                None if robot.urdf_path is None else find_srdf(robot.urdf_path))
            if self.srdf is not None:
                pin.removeCollisionPairs(self.model, geom, str(self.srdf))
            else:
                self._remove_adjacent(geom)
        else:
            self.srdf = None
        self.n_self = len(geom.collisionPairs)
        # the floor: a half-space attached to the world, paired with every moving geometry
        self.floor = float(floor)
        plane = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, self.floor]))
        fid = geom.addGeometryObject(pin.GeometryObject("floor", 0, 0, placement, plane))
        if with_floor:
            for k in range(self.n_links):
                if geom.geometryObjects[k].parentJoint != 0:
                    geom.addCollisionPair(pin.CollisionPair(k, fid))
        self.fid = fid
        self.names = [g.name for g in geom.geometryObjects]
        self._set(geom)
        self.dropped: list[tuple[str, str]] = []

    def _set(self, geom: pin.GeometryModel) -> None:
        self.geom = geom
        self.data = self.model.createData()
        self.gdata = geom.createData()
        self._is_floor = np.array([self.fid in (p.first, p.second) for p in geom.collisionPairs],
                                  dtype=bool)

    def drop_pairs_closer_than(self, q: np.ndarray, distance: float) -> list[tuple[str, str]]:
        """Stop checking the link pairs that are closer than ``distance`` at ``q`` (a reference
        posture: such links touch by design, as a setup assistant would mark them); returns them.
        """
        d = self.distances(q)
        keep: list[pin.CollisionPair] = []
        drop: list[pin.CollisionPair] = []
        for p, dist, fl in zip(self.geom.collisionPairs, d, self._is_floor, strict=True):
            (keep if fl or dist >= distance else drop).append(p)
        if drop:
            self.geom.removeAllCollisionPairs()
            for p in keep:
                self.geom.addCollisionPair(p)
            self._set(self.geom)
        self.dropped += [(self.names[p.first], self.names[p.second]) for p in drop]
        self.n_self = int((~self._is_floor).sum())
        return self.dropped

    def _remove_adjacent(self, geom: pin.GeometryModel) -> None:
        parents = self.model.parents
        keep = []
        for p in geom.collisionPairs:
            ja = geom.geometryObjects[p.first].parentJoint
            jb = geom.geometryObjects[p.second].parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            keep.append(p)
        geom.removeAllCollisionPairs()
        for p in keep:
            geom.addCollisionPair(p)

    @property
    def has_geometry(self) -> bool:
        """Whether the URDF has collision geometry at all."""
        return self.n_links > 0

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance of every checked pair at one configuration in m (self, then floor)."""
        q = np.asarray(q, float)
        pin.computeDistances(self.model, self.data, self.geom, self.gdata, q)
        return np.array([r.min_distance for r in self.gdata.distanceResults])

    def split(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(self distances, floor distances)`` of :meth:`distances`' output (last axis)."""
        return d[..., ~self._is_floor], d[..., self._is_floor]

    def report(self, Q: np.ndarray) -> ClearanceReport:
        """Smallest self and floor distances over the configurations ``Q (N, nq)``."""
        D = np.array([self.distances(q) for q in Q])
        ds, df = self.split(D)
        pairs = [p for p, f in zip(self.geom.collisionPairs, self._is_floor, strict=True)
                 if not f]
        floors = [p for p, f in zip(self.geom.collisionPairs, self._is_floor, strict=True) if f]
        if ds.size:
            k, i = np.unravel_index(np.argmin(ds), ds.shape)
            sp = (self.names[pairs[i].first], self.names[pairs[i].second])
            smin, st = float(ds[k, i]), int(k)
        else:
            smin, sp, st = float("inf"), ("", ""), -1
        if df.size:
            kf, i = np.unravel_index(np.argmin(df), df.shape)
            p = floors[i]
            fname = self.names[p.first if self.names[p.first] != "floor" else p.second]
            fmin, ft = float(df[kf, i]), int(kf)
        else:
            fmin, fname, ft = float("inf"), "", -1
        return ClearanceReport(smin, sp, st, fmin, fname, ft)
