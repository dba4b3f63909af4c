"""Pushes anywhere on the arm (:class:`~forceobs.sim.push.Push`, forces in N at link points):
loaded from JSON/TOML, checked against the robot, drawn at random on the collision surface, and
simulated while the arm holds a pose or moves (:func:`simulate_pushes`). The log carries the
truth (``settings["pushes"]``, ``tau_ext``, ``contact``); :func:`push_truth` gives the point and
force per sample in world axes. docs/simulator.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.sim.push import Push, link_frame, parse_pushes
from forceobs.sim.simulate import simulate_reference

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


def load_pushes(path: str | Path) -> list[Push]:
    """Pushes from a JSON file (a list of push objects, or ``{"pushes": [...]}``) or a TOML file
    (``[[push]]`` tables); each push as :meth:`Push.from_dict` (force, or magnitude and
    direction).

    Raises:
        InvalidParameter: No such file, another suffix, or a bad push (named by its number,
            counted from 1, and the file).
        ForceobsError: The file does not parse.
    """
    import json
    import tomllib

    file = Path(path).expanduser()
    suffix = file.suffix.lower()
    if suffix not in (".json", ".toml"):
        raise InvalidParameter("--pushes", str(path), "give a .json or .toml file of pushes, or "
                               "random:N")
    if not file.is_file():
        raise InvalidParameter("--pushes", str(path), "no such file; give a .json or .toml "
                               "file of pushes, or random:N")
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:                         # unreadable (permissions, a folder, ...)
        raise ForceobsError(f"{file}: cannot be read ({exc.strerror or exc})") from None
    try:
        data: Any = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ForceobsError(f"{file}: not valid {suffix[1:].upper()} ({exc})") from None
    if isinstance(data, dict):
        keys = [k for k in ("pushes", "push") if k in data]
        if len(keys) != 1 or set(data) != set(keys):
            raise ForceobsError(f"{file}: expected one list 'pushes' (JSON) or [[push]] tables "
                                f"(TOML) and nothing else, got keys {sorted(data)}")
        data = data[keys[0]]
    if not isinstance(data, list) or not data:
        raise ForceobsError(f"{file}: no pushes; give a list of push objects with link, point, "
                            "force (or magnitude and direction), start, duration")
    out = []
    for i, d in enumerate(data, 1):
        try:
            out.append(Push.from_dict(d))
        except InvalidParameter as exc:
            raise ForceobsError(f"{file}, push {i}: {exc}") from None
    return out


def check_pushes(robot: Robot, pushes: Sequence[Push], t_end: float, *, surface: Any = None,
                 max_distance: float = 0.01) -> list[str]:
    """Refuse pushes that do not fit the run; returns warnings (links without a surface).

    Args:
        t_end: End of the log in s (it starts at 0).
        surface: The sampled collision surface (:func:`~forceobs.observers.contact.
            surface_from_robot`), or ``None``: the points are then not checked.
        max_distance: Largest distance in m from a point to its link's sampled surface.

    Raises:
        FrameNotFound: A link the robot does not have (with the closest names).
        InvalidParameter: A link fixed to the world, a window outside ``[0, t_end]``, or a point
            farther than ``max_distance`` from its link's surface (how far, the nearest point).
    """
    warnings = []
    model = robot.model
    for i, p in enumerate(pushes, 1):
        fid = link_frame(robot, p.link)
        if int(model.frames[fid].parentJoint) == 0:
            raise InvalidParameter(f"push {i} link", p.link, "is fixed to the world; a push "
                                   "there reaches no joint")
        if p.start < 0 or p.end > t_end + 1e-9:
            raise InvalidParameter(f"push {i} window", f"{p.start:g}-{p.end:g} s",
                                   f"is outside the log's time 0-{t_end:g} s; give a later "
                                   "start, a shorter duration or a longer --duration")
        if surface is None:
            continue
        if p.link not in surface.names:
            warnings.append(f"push {i}: link {p.link!r} has no collision surface; its point "
                            f"{p.point.tolist()} is not checked")
            continue
        li = surface.names.index(p.link)
        idx = np.flatnonzero(surface.link == li)
        pts = surface.in_link_frame(model, idx)
        d = np.linalg.norm(pts - p.point, axis=1)
        k = int(np.argmin(d))
        if d[k] > max_distance:
            near = np.round(pts[k], 4).tolist()
            raise InvalidParameter(f"push {i} point", p.point.tolist(),
                                   f"is {d[k]:.3f} m from the collision surface of {p.link!r} "
                                   f"(nearest surface point {near} m, link frame); give a point "
                                   f"within {max_distance:g} m of it")
        if p.frame == "link":        # a push points into the surface: along -n (link frame)
            R = model.frames[int(surface.frames[li])].placement.rotation
            n_link = surface.normals[idx[k]] @ R
            if float(-p.force @ n_link) < 0.0:
                warnings.append(f"push {i}: its force {np.round(p.force, 3).tolist()} N points "
                                f"out of {p.link!r}'s surface at {p.point.tolist()} (a pull; "
                                "the localizer assumes pushes into the surface)")
    return warnings


def push_links(surface: Any, model: pin.Model, first_dof: int = 2) -> list[str]:
    """Links of ``surface`` whose parent joint has velocity index ``>= first_dof`` (2: the
    links from the third joint outward)."""
    return [n for li, n in enumerate(surface.names)
            if model.joints[int(surface.joints[li])].idx_v >= first_dof]


def random_push(robot: Robot, surface: Any, links: Sequence[str], rng: np.random.Generator, *,
                start: float, duration: float, rise: float = 0.05, mu: float = 0.5,
                force: tuple[float, float] = (10.0, 50.0)) -> Push:
    """One push at a random surface point of a random one of ``links``, inside the friction cone.

    Tilted from the inward normal by up to 0.8 ``atan(mu)`` towards a random tangent, magnitude
    uniform in ``force`` N; ``start``, ``duration``, ``rise`` in s.
    """
    li = surface.names.index(links[int(rng.integers(len(links)))])
    idx = rng.choice(np.flatnonzero(surface.link == li))
    point = surface.in_link_frame(robot.model, idx)[0]
    jMb = robot.model.frames[int(surface.frames[li])].placement
    n = jMb.rotation.T @ surface.normals[idx]             # outward normal, link frame
    t = np.cross(n, rng.normal(size=3))
    t /= np.linalg.norm(t)
    tilt = rng.uniform(0, 0.8 * math.atan(mu))
    u = -math.cos(tilt) * n + math.sin(tilt) * t
    mag = rng.uniform(*force)
    return Push(surface.names[li], point, mag * u, start=start, duration=duration, rise=rise)


def random_pushes(robot: Robot, surface: Any, n: int, rng: np.random.Generator, *,
                  t_end: float, t_start: float = 0.3, duration: float = 0.6,
                  rise: float = 0.05, mu: float = 0.5, force: tuple[float, float] = (10.0, 50.0),
                  first_dof: int = 2) -> list[Push]:
    """``n`` pushes one after the other (:func:`random_push` each): the span ``[t_start,
    t_end - 0.2 s]`` cut into ``n`` equal slots, each push ``min(duration, 0.6 slot)`` long,
    starting at a random time in the first part of its slot, so that at least a fifth of a
    slot stays free between two pushes (and ``t_start`` before the first).

    Raises:
        InvalidParameter: ``n < 1``, no link from joint ``first_dof`` outward with a surface, or
            slots shorter than 0.2 s (the minimum run length is named).
    """
    if int(n) != n or n < 1:
        raise InvalidParameter("pushes", n, "random:N needs a whole number N >= 1")
    links = push_links(surface, robot.model, first_dof)
    if not links:
        raise InvalidParameter("robot", robot.name, "has no link with collision geometry from "
                               f"joint {first_dof + 1} outward to push at random; give a pushes "
                               "file")
    slot = (t_end - 0.2 - t_start) / n
    if slot < 0.2:
        raise InvalidParameter("--duration", t_end, f"is too short for {n} random pushes (0.2 s "
                               f"each at least, after {t_start:g} s free): give at least "
                               f"{t_start + 0.2 + 0.2 * n:g} s")
    length = min(duration, 0.6 * slot)
    r = min(rise, 0.5 * length)
    out = []
    for i in range(int(n)):
        start = t_start + i * slot + rng.uniform(0.0, 0.5 * (slot - length))
        out.append(random_push(robot, surface, links, rng, start=start, duration=length,
                               rise=r, mu=mu, force=force))
    return out


@dataclass
class PushTruth:
    """Ground truth of a log's pushes, per sample (world axes).

    Attributes:
        pushes: The pushes.
        force: Force in N, shape (N, n_push, 3), world axes (zero outside the window).
        point: Point in m, shape (N, n_push, 3), world.
        active: Push in contact (force > 0), shape (N, n_push).
    """

    pushes: list[Push]
    force: np.ndarray
    point: np.ndarray
    active: np.ndarray


def push_truth(robot: Robot, log) -> PushTruth | None:
    """Per-sample truth of the pushes recorded in ``log.settings["pushes"]`` (``None``: none)."""
    spec = (log.settings or {}).get("pushes")
    if not spec:
        return None
    pushes = parse_pushes(spec)
    n, m = len(log.t), len(pushes)
    F, P = np.zeros((n, m, 3)), np.zeros((n, m, 3))
    S = np.stack([p.scale(log.t) for p in pushes], axis=1)
    for i, p in enumerate(pushes):        # placements of the link frame over the log, batched
        pos, rot = robot.dynamics.frame_placement_batch(log.q, link_frame(robot, p.link))
        P[:, i] = pos + rot @ np.asarray(p.point, float)
        f = rot @ np.asarray(p.force, float) if p.frame == "link" else np.asarray(p.force, float)
        F[:, i] = S[:, i, None] * f
    return PushTruth(pushes, F, P, S > 0)


def sinusoid_reference(q0: np.ndarray, amplitude: np.ndarray, frequency: np.ndarray,
                       duration: float, control_dt: float, phase: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A joint motion ``q0 + a sin(2 pi f t + phi) - a sin(phi)`` (starts at ``q0``) with its
    exact velocity and acceleration; ``amplitude = 0`` holds the pose.

    Returns:
        ``t (N,)``, ``q (N, n)``, ``v (N, n)``, ``a (N, n)``.
    """
    q0 = np.asarray(q0, float)
    a = np.broadcast_to(np.asarray(amplitude, float), q0.shape)
    w = 2 * np.pi * np.broadcast_to(np.asarray(frequency, float), q0.shape)
    ph = np.zeros_like(q0) if phase is None else np.asarray(phase, float)
    if not (duration > 0 and control_dt > 0):
        raise InvalidParameter("duration", duration, "duration and control_dt must be > 0 s")
    t = np.arange(int(round(duration / control_dt)) + 1) * control_dt
    arg = np.outer(t, w) + ph
    # start at rest: a velocity envelope (1 - cos) over the first 0.2 s would change the
    # spectrum; instead the reference starts moving and the controller starts on it
    q = q0 + a * (np.sin(arg) - np.sin(ph))
    v = a * w * np.cos(arg)
    acc = -a * w * w * np.sin(arg)
    return t, q, v, acc


def simulate_pushes(robot: Robot, pushes: Sequence[Push | dict], *, q0: np.ndarray,
                    duration: float, amplitude: Any = 0.0, frequency: Any = 0.25,
                    phase: np.ndarray | None = None, control_dt: float = 1e-3,
                    dt: float = 1e-4, **kw: Any):
    """Simulate pushes while the arm holds ``q0`` (``amplitude = 0``) or moves sinusoidally.

    Amplitudes in rad, frequencies in Hz, phases in rad (per joint or one), periods in s; ``**kw``
    go to :func:`~forceobs.sim.simulate.simulate_reference`. Returns the
    :class:`~forceobs.JointLog`; ``settings["pushes"]`` holds the truth.
    """
    t, q, v, a = sinusoid_reference(q0, amplitude, frequency, duration, control_dt, phase)
    check_limits(robot, q)
    return simulate_reference(robot, t, q, v, a, dt=dt, pushes=list(pushes), **kw)


def check_limits(robot: Robot, q: np.ndarray) -> None:
    """Refuse a joint reference ``q (N, nq)`` that leaves a joint's position limits.

    Raises:
        InvalidParameter: Names the joint, the range the reference spans and the limits.
    """
    out = outside_limits(robot, q)
    if out is not None:
        name, k = out
        lo, hi, qmin, qmax = robot.lower_limits, robot.upper_limits, q.min(axis=0), q.max(axis=0)
        raise InvalidParameter(f"joint {name}", f"{qmin[k]:.3f}..{qmax[k]:.3f}",
                               f"the motion leaves the joint limits [{lo[k]:.3f}, "
                               f"{hi[k]:.3f}]; lower the amplitude or move the start posture")


def outside_limits(robot: Robot, q: np.ndarray) -> tuple[str, int] | None:
    """The first 1-DoF joint (name, configuration index) that configurations ``q (..., nq)``
    take outside its position limits (1e-9 of slack), or ``None``."""
    lo, hi = robot.lower_limits, robot.upper_limits
    q = np.atleast_2d(np.asarray(q, float))
    qmin, qmax = q.min(axis=0), q.max(axis=0)
    model = robot.model
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        k = j.idx_q
        if j.nq == 1 and (qmin[k] < lo[k] - 1e-9 or qmax[k] > hi[k] + 1e-9):
            return str(model.names[jid]), k
    return None
