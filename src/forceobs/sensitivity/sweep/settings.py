"""What a sweep is: its settings, the levels, and the keys its cache files are named by."""

from __future__ import annotations

import functools
import hashlib
import json
import math
import numbers
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.sensitivity import perturb
from forceobs.version import __version__

AXES = ("x", "y", "z")
DEFAULT_LEVELS = tuple(float(x) for x in range(-10, 11))
CACHE_VERSION = 1
PART_VERSION = 2
#: Largest contact-frame offset level in mm (1 m: beyond any tool of an arm).
MAX_OFFSET_MM = 1000.0


#: Most levels of one sweep (the thesis studies use 21).
MAX_LEVELS = 1000


def parse_levels(text: str) -> tuple[float, ...]:
    """Levels from ``START:STOP:STEP`` (inclusive, e.g. ``-10:10:1``) or ``a,b,c``."""
    try:
        if ":" in text:
            a, b, s = (float(x) for x in text.split(":"))
            if not s > 0 or b < a:
                raise ValueError
            from forceobs.limits import check_count

            check_count("--levels", text, (b - a) / s + 1, MAX_LEVELS, "levels",
                        "raise STEP (each level is a run of the observer per target)")
            n = int(round((b - a) / s))
            vals = a + s * np.arange(n + 1)
            vals = vals[vals <= b + 1e-9 * max(1.0, abs(b))]
        else:
            vals = np.array([float(x) for x in text.split(",") if x.strip()])
    except InvalidParameter:
        raise
    except ValueError:
        raise InvalidParameter("--levels", text, "use START:STOP:STEP with STEP > 0 and "
                               "START <= STOP (e.g. -10:10:1) or a list like -5,0,5") from None
    vals = np.unique(np.round(vals, 12))
    if len(vals) > MAX_LEVELS:
        from forceobs.limits import check_count

        check_count("--levels", text, len(vals), MAX_LEVELS, "levels", "give fewer levels")
    if len(vals) < 2 or not np.isfinite(vals).all():
        raise InvalidParameter("--levels", text, "needs at least two finite levels")
    return tuple(float(v) for v in vals)


@dataclass
class SweepSettings:
    """Everything that defines a sweep (saved with every figure in summary.json; docs/sweep.md).

    Attributes:
        robot: Robot name or URDF path (true robot and nominal observer model).
        trajectories: Built-in trajectory names of the simulator (``wipe1``, ``wipe2``).
        parameters: Parameters to perturb (:data:`~.perturb.PARAMETERS`).
        levels: Uncertainty levels in % (in mm for ``offset``), both signs.
        gain, method, torque_hold: The observer (K in 1/s).
        friction: True friction of the simulation and nominal friction of the observer.
        window: MAPE window: ``"contact"`` (trimmed by ``window_margin`` s) or ``(t0, t1)`` in s.
        mape_limit: MAPE in % that defines the usable-uncertainty threshold (thesis: 10 %).
        dt, control_dt: Simulation step and controller (logging) period, s; ``force``: N.
        payload_mass: Point payload in kg for robots without a payload frame.
        joint: Target of the one-joint figures (default the second joint, as in the thesis).
        exact_rerun: Re-run the observer at every level instead of superposing (cross-check).
        robot_model: :meth:`forceobs.Robot.fingerprint` of the loaded robot (cache key).
        logs: With ``--log``: trajectory name -> :func:`log_digest` of its log (cache key).
        friction_model: Digest of the friction's numbers (cache key, :func:`content_keys`).
    """

    robot: str = "ulna7"
    trajectories: tuple[str, ...] = ("wipe1", "wipe2")
    parameters: tuple[str, ...] = ("coulomb",)
    levels: tuple[float, ...] = DEFAULT_LEVELS
    gain: float = 1000.0
    method: str = "exact"
    torque_hold: str = "zoh"
    friction: str = "robot"
    window: str | tuple[float, float] = "contact"
    window_margin: float = 0.5
    mape_limit: float = 10.0
    dt: float = 1e-4
    control_dt: float = 1e-3
    force: float = 10.0
    frame: str | None = None
    payload_mass: float = 1.0
    joint: str | None = None
    exact_rerun: bool = False
    robot_model: str = ""
    logs: dict[str, str] = field(default_factory=dict)
    friction_model: str = ""

    def __post_init__(self) -> None:
        self.trajectories = tuple(self.trajectories)
        self.parameters = tuple(perturb.check_parameter(p) for p in self.parameters)
        self.levels = tuple(float(x) for x in self.levels)
        if isinstance(self.window, list):
            self.window = tuple(self.window)
        if not self.trajectories:
            raise InvalidParameter("trajectories", self.trajectories, "give at least one")
        if len(set(self.levels)) < 2:
            raise InvalidParameter("levels", self.levels, "needs at least two distinct levels")
        for name in ("gain", "dt", "control_dt", "mape_limit"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, numbers.Real) or not (
                    math.isfinite(float(val)) and float(val) > 0):
                raise InvalidParameter(name, val, "must be a positive number")
            setattr(self, name, float(val))          # numpy numbers too, JSON-ready
        if "offset" in self.parameters and max(abs(x) for x in self.levels) > MAX_OFFSET_MM:
            # a contact-frame error, not a point kilometres away whose force no longer varies
            raise InvalidParameter("levels", max(self.levels, key=abs), f"an offset level is "
                                   f"the contact frame's position error in mm: give levels "
                                   f"within +-{MAX_OFFSET_MM:g} mm")
        relative = [p for p in self.parameters if p != "offset"]
        if relative and min(self.levels) <= -100.0:
            # -100 % of a mass or a friction is none at all; below it a negative one
            raise InvalidParameter("levels", min(self.levels), f"a level of "
                                   f"{', '.join(relative)} is in % of the nominal value: give "
                                   "levels above -100")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        d = asdict(self)
        d["trajectories"] = list(self.trajectories)
        d["parameters"] = list(self.parameters)
        d["levels"] = list(self.levels)
        d["window"] = self.window if isinstance(self.window, str) else list(self.window)
        return d

    def sim_key(self, trajectory: str) -> dict[str, Any]:
        """What the ground truth of one trajectory depends on."""
        # the friction by its numbers when known (a file is edited in place), else its name
        return {"robot": self.robot, "trajectory": trajectory, "dt": self.dt,
                "control_dt": self.control_dt, "force": self.force,
                "friction": self.friction_model or self.friction, "v": CACHE_VERSION,
                "code": f"{__version__}+{code_digest()}",
                **({"model": self.robot_model} if self.robot_model else {})}

    def part_key(self, trajectory: str, parameter: str) -> dict[str, Any]:
        """What the results of one trajectory and parameter depend on."""
        d = self.to_dict()
        for k in ("trajectories", "parameters", "mape_limit"):
            d.pop(k)
        d.update(trajectory=trajectory, parameter=parameter, sim=self.sim_key(trajectory),
                 part_version=PART_VERSION, logs=self.logs.get(trajectory))
        return d


def content_keys(settings: SweepSettings, robot: Any) -> None:
    """Set ``robot_model`` and ``friction_model`` from the loaded robot and the friction's
    numbers, so that every cache key follows the contents, never a file's name."""
    from forceobs.friction import load_friction

    settings.robot_model = robot.fingerprint()
    friction = load_friction(settings.friction, robot, check_robot=False)
    settings.friction_model = digest(None if friction is None else friction.to_dict())


#: The packages whose code a cached simulation or part follows (the simulator, the model, the
#: friction law, the observer, the sweep): editing any of them keys new cache files.
CODE_PACKAGES = ("friction", "io", "model", "observers", "sensitivity", "sim")


@functools.cache
def code_digest() -> str:
    """Short hash of the source of :data:`CODE_PACKAGES` (a development tree's version stays
    while its code changes)."""
    root = Path(__file__).resolve().parents[2]                       # src/forceobs
    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def digest(obj: Any) -> str:
    """Short stable hash of a JSON-ready object (cache keys)."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]


def logs_digests(logs: dict[str, Any]) -> dict[str, str]:
    """:func:`log_digest` of each given log by trajectory name (``SweepSettings.logs``)."""
    return {name: log_digest(lg.t, lg.q, lg.v, lg.tau) for name, lg in logs.items()}


def log_digest(t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> str:
    """A short hash of a log's signals (what a study on that log depends on)."""
    h = hashlib.sha256()
    for a in (t, q, v, tau):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()[:16]

