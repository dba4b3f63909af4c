"""The 5-phase wiping task of thesis 001, sec. 4.1 (descend, penetrate, wipe, leave, rise; 5 s by
default) as a smooth Cartesian reference in the table frame (x, y on the surface, z along its
normal, m): minimum-jerk segments, the press ramping the force as a smoothstep. docs/simulator.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.sim.setup import robot_setup

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

PHASES = ("descend", "penetrate", "wipe", "leave", "rise")


def min_jerk(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk time law on ``u`` in [0, 1]: ``s``, ``ds/du``, ``d2s/du2``."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u * u)
    ds = 30 * u * u * (1 - u) ** 2
    dds = 60 * u * (1 - u) * (1 - 2 * u)
    return s, ds, dds


def press(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth fraction of the press phase and its u-derivatives: ``x / x_p = c(u)^(1/alpha)``.

    The normal force ``F = k x^alpha`` (eq. 4.1) then follows ``F_d c(u)`` with the cubic
    smoothstep ``c = 3 u^2 - 2 u^3``: the ramp that starts and ends with zero force rate and has
    the least ``integral of Fdot^2``, hence the smallest lag error of a first-order observer
    (``e ~ Fdot / K``). Written for the Hertz exponent 1.5 (``x / x_p = c^(2/3)``); the depth
    acceleration is unbounded only at the touch-down instant (reported as 0 there).
    """
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    c = u * u * (3.0 - 2.0 * u)
    dc = 6.0 * u * (1.0 - u)
    ddc = 6.0 - 12.0 * u
    pos = c > 0.0
    cs = np.where(pos, c, 1.0)
    r = np.cbrt(cs)
    x = np.where(pos, r * r, 0.0)
    dx = np.where(pos, (2.0 / 3.0) * dc / r, 0.0)
    ddx = np.where(pos, (2.0 / 3.0) * (ddc / r - dc * dc / (3.0 * cs * r)), 0.0)
    return x, dx, ddx


@dataclass
class WipingTask:
    """A wiping task: waypoints on the table and the timing of the five phases.

    Attributes:
        waypoints: Wipe path in the table frame, m, shape (M, 2) with M >= 2 (straight segments).
        height: Start and end height of the tool above the surface in m.
        durations: Durations of the five phases in s (thesis: 1, 0.5, 2, 0.5, 1).
        orientation: Tool orientation: ``"down"`` (tool z-axis against the surface normal, the
            heading taken from the start posture), ``None`` (position only, thesis Alg. 1) or a
            3x3 rotation in the table frame.
        name: A label for logs and plots.
    """

    waypoints: np.ndarray
    height: float = 0.10
    durations: tuple[float, ...] = (1.0, 0.5, 2.0, 0.5, 1.0)
    orientation: Any = "down"
    name: str = "custom"

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, float)
        if w.ndim != 2 or w.shape[1] != 2 or len(w) < 2 or not np.isfinite(w).all():
            raise InvalidParameter("waypoints", self.waypoints,
                                   "need at least 2 finite [x, y] points in the table frame (m)")
        if (np.linalg.norm(np.diff(w, axis=0), axis=1) <= 0).any():
            raise InvalidParameter("waypoints", w.tolist(), "consecutive waypoints must differ")
        self.waypoints = w
        d = tuple(float(x) for x in self.durations)
        if len(d) != 5 or min(d) <= 0:
            raise InvalidParameter("durations", self.durations, "need 5 phase durations > 0 s")
        self.durations = d
        if not self.height > 0:
            raise InvalidParameter("height", self.height, "must be > 0 m above the surface")
        if self.orientation is not None and not isinstance(self.orientation, str):
            R = np.asarray(self.orientation, float)
            if R.shape != (3, 3):
                raise InvalidParameter("orientation", self.orientation,
                                       "use 'down', None or a 3x3 rotation (table frame)")
            self.orientation = R
        elif isinstance(self.orientation, str) and self.orientation != "down":
            raise InvalidParameter("orientation", self.orientation, "use 'down', None or a 3x3 "
                                                                   "rotation (table frame)")

    @property
    def duration(self) -> float:
        """Total duration in s."""
        return float(sum(self.durations))

    @property
    def phase_starts(self) -> np.ndarray:
        """Start time of each phase in s, shape (6,) (the last entry is the end)."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        o = self.orientation
        return {"name": self.name, "waypoints": self.waypoints.tolist(), "height": self.height,
                "durations": list(self.durations),
                "orientation": o.tolist() if isinstance(o, np.ndarray) else o}

    def cartesian(self, t: np.ndarray, depth: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Tool reference in the table frame at times ``t``.

        Args:
            t: Times in s, shape (N,).
            depth: Penetration depth of phases 2-4 in m (eq. 4.2).

        Returns:
            Position (N, 3) m, velocity (N, 3) m/s, acceleration (N, 3) m/s^2, phase (N,) 1..5.
        """
        t = np.asarray(t, float)
        n = len(t)
        p = np.zeros((n, 3))
        v = np.zeros((n, 3))
        a = np.zeros((n, 3))
        starts = self.phase_starts
        phase = np.clip(np.searchsorted(starts, t, side="right"), 1, 5)
        w = self.waypoints
        for k in range(5):
            m = phase == k + 1
            if not m.any():
                continue
            T = self.durations[k]
            u = (t[m] - starts[k]) / T
            if k in (1, 3):  # press / release: depth (F(t)/k)^(1/alpha), eq. 4.2
                xs, dxs, ddxs = press(u if k == 1 else 1.0 - u)
                sgn = 1.0 if k == 1 else -1.0
                p[m, :2] = w[0] if k == 1 else w[-1]
                p[m, 2] = -depth * xs
                v[m, 2] = -depth * sgn * dxs / T
                a[m, 2] = -depth * ddxs / T ** 2
                continue
            if k != 2:
                xy = w[0] if k < 2 else w[-1]
                z0, z1 = (self.height, 0.0) if k == 0 else (0.0, self.height)  # approach, lift
                s, ds, dds = min_jerk(u)
                p[m, :2] = xy
                p[m, 2] = z0 + (z1 - z0) * s
                v[m, 2] = (z1 - z0) * ds / T
                a[m, 2] = (z1 - z0) * dds / T ** 2
                continue
            # wipe: one minimum-jerk segment per waypoint pair, time shared by length
            seg = np.diff(w, axis=0)
            length = np.linalg.norm(seg, axis=1)
            bounds = np.concatenate([[0.0], np.cumsum(length) / length.sum()])
            idx = np.clip(np.searchsorted(bounds, u, side="right") - 1, 0, len(seg) - 1)
            Ts = T * (bounds[idx + 1] - bounds[idx])
            us = (u - bounds[idx]) * T / Ts
            s, ds, dds = min_jerk(us)
            p[m, :2] = w[idx] + seg[idx] * s[:, None]
            v[m, :2] = seg[idx] * (ds / Ts)[:, None]
            a[m, :2] = seg[idx] * (dds / Ts ** 2)[:, None]
            p[m, 2] = -depth
        return p, v, a, phase.astype(int)


BUILTIN_TASKS = ("wipe1", "wipe2")


def builtin_task(name: str, robot: Robot | None = None, frame: str | int | None = None, *,
                 half_span: float | None = None) -> WipingTask:
    """One of the built-in wiping tasks (thesis fig. 4.1: two wiping directions).

    ``wipe1`` wipes along the table diagonal from (-s, -s) to (+s, +s), ``wipe2`` along the
    other diagonal, shifted towards the base, from (+s/2, -s) to (-3s/2, +s), with ``s`` = 0.1 m
    (centred, the second diagonal would be the mirror image of the first for an arm that is
    symmetric about its x-z plane, and would give the same sensitivities); with ``robot``, ``s``
    and the start height come from its set-up (:func:`forceobs.sim.setup.robot_setup`) for the
    contact ``frame`` (default: its tool frame); ``half_span`` sets ``s`` (and the start
    height) directly, e.g. to fit a table the user placed.

    Raises:
        InvalidParameter: Unknown task name (lists the built-in ones).
    """
    key = str(name).lower()
    if key not in BUILTIN_TASKS:
        raise InvalidParameter("trajectory", name, f"use one of {', '.join(BUILTIN_TASKS)}, or "
                                                   "a WipingTask / JSON file with waypoints")
    s, height = 0.10, 0.10
    if half_span is not None:
        if not (np.isfinite(half_span) and half_span > 0):
            raise InvalidParameter("half_span", half_span, "must be > 0 m")
        s = height = float(half_span)
    elif robot is not None:
        setup = robot_setup(robot, frame)
        s, height = setup.half_span, setup.height
    pts = [[-s, -s], [s, s]] if key == "wipe1" else [[0.5 * s, -s], [-1.5 * s, s]]
    return WipingTask(np.array(pts), height=height, name=key)


@dataclass
class Reference:
    """A joint reference sampled at the control rate (what the controller tracks).

    Attributes:
        t: Times in s, shape (N,).
        q: Joint positions, shape (N, nq).
        v: Joint velocities, shape (N, nv).
        a: Joint accelerations, shape (N, nv).
        phase: Task phase per sample (1..5), or zeros for a free-motion reference.
        x: Tool reference position in the world frame (N, 3) m, or ``None``.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    phase: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    x: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.phase.size == 0:  # not given: a free-motion reference
            self.phase = np.zeros(len(self.t), dtype=int)
