"""Joint friction models, presets and their JSON files.

Convention (DESIGN.md): friction dissipates, ``M qdd + C qd + g = tau + tau_ext - tau_f(qd)`` with
``tau_f = Fc sign(qd) + Fv qd (+ F0)`` (thesis 001, eq. 3.4). The sign can be smoothed with
``tanh(qd / v_s)``. Models are looked up by ``kind`` in JSON files keyed by joint name::

    {"kind": "coulomb-viscous", "velocity_scale": 0.0,
     "joints": {"joint1": {"Fc": 3.0, "Fv": 3.0, "F0": 0.0}, ...}}
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .errors import ForceobsError, InvalidParameter
from .files import read_json_object, write_text_atomic

if TYPE_CHECKING:
    from .robot import Robot


class FrictionModel:
    """Base of joint friction models: ``torque(v)`` is the friction torque ``tau_f`` in N m.

    Subclasses register by ``kind`` and implement :meth:`torque`, :meth:`to_dict` and
    :meth:`from_dict`. ``joint_names`` gives the order of the per-joint arrays.
    """

    kind: ClassVar[str] = ""
    registry: ClassVar[dict[str, type[FrictionModel]]] = {}
    joint_names: list[str]

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if cls.kind:
            FrictionModel.registry[cls.kind] = cls

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque in N m for velocities ``v`` (nv,) or (N, nv)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary with ``kind`` and per-joint parameters by joint name."""
        raise NotImplementedError

    @classmethod
    def from_dict(cls, data: dict[str, Any], joint_names: Sequence[str] | None = None
                  ) -> FrictionModel:
        """Build from :meth:`to_dict` output, ordered as ``joint_names`` when given."""
        raise NotImplementedError

    def save(self, path: str | Path) -> None:
        """Write the model as JSON, atomically."""
        write_text_atomic(Path(path), json.dumps(self.to_dict(), indent=2) + "\n")


@dataclass
class CoulombViscous(FrictionModel):
    """Coulomb + viscous (+ constant offset) joint friction, per joint.

    ``tau_f = Fc * s(v) + Fv * v + F0`` with ``s = sign`` or ``tanh(v / velocity_scale)``.

    Attributes:
        joint_names: One name per joint (velocity order).
        Fc: Coulomb friction in N m, shape (nv,), non-negative.
        Fv: Viscous friction in N m s/rad, shape (nv,), non-negative.
        F0: Constant offset in N m, shape (nv,) (zero by default).
        velocity_scale: Smoothing velocity of the sign in rad/s; 0 for the exact sign.
    """

    kind: ClassVar[str] = "coulomb-viscous"
    joint_names: list[str]
    Fc: np.ndarray
    Fv: np.ndarray
    F0: np.ndarray = field(default=None)  # type: ignore[assignment]
    velocity_scale: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        self.Fc = _per_joint("Fc", self.Fc, n)
        self.Fv = _per_joint("Fv", self.Fv, n)
        self.F0 = np.zeros(n) if self.F0 is None else _per_joint("F0", self.F0, n)
        if self.velocity_scale < 0 or not np.isfinite(self.velocity_scale):
            raise InvalidParameter("velocity_scale", self.velocity_scale,
                                   "must be >= 0 rad/s (0 = exact sign)")

    def sign(self, v: np.ndarray) -> np.ndarray:
        """``sign(v)``, or ``tanh(v / velocity_scale)`` when smoothing is on."""
        v = np.asarray(v, float)
        if self.velocity_scale > 0:
            return np.tanh(v / self.velocity_scale)
        return np.sign(v)

    def torque(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, float)
        return self.Fc * self.sign(v) + self.Fv * v + self.F0

    def regressor(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The columns of ``tau_f`` linear in Fc and Fv: ``(s(v), v)``, each shaped like ``v``."""
        v = np.asarray(v, float)
        return self.sign(v), v

    def scaled(self, fc: float | np.ndarray = 1.0, fv: float | np.ndarray = 1.0
               ) -> CoulombViscous:
        """A copy with Fc and Fv multiplied by factors (scalars or per joint)."""
        return CoulombViscous(list(self.joint_names), self.Fc * fc, self.Fv * fv, self.F0.copy(),
                              self.velocity_scale)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "velocity_scale": float(self.velocity_scale),
            "joints": {n: {"Fc": float(c), "Fv": float(v), "F0": float(o)}
                       for n, c, v, o in zip(self.joint_names, self.Fc, self.Fv, self.F0,
                                             strict=True)},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], joint_names: Sequence[str] | None = None
                  ) -> CoulombViscous:
        joints = _joints_table(data, joint_names)
        names = list(joints)
        get = lambda key: [float(joints[n].get(key, 0.0)) for n in names]  # noqa: E731
        return cls(names, np.array(get("Fc")), np.array(get("Fv")), np.array(get("F0")),
                   float(data.get("velocity_scale", 0.0)))


def _per_joint(name: str, value: Any, n: int) -> np.ndarray:
    a = np.broadcast_to(np.asarray(value, float), (n,)).copy() if np.ndim(value) == 0 else \
        np.asarray(value, float).copy()
    if a.shape != (n,):
        raise InvalidParameter(name, value, f"needs one value per joint ({n})")
    if not np.isfinite(a).all():
        raise InvalidParameter(name, value, "must be finite")
    return a


def _joints_table(data: dict[str, Any], joint_names: Sequence[str] | None) -> dict[str, dict]:
    """The ``joints`` table ordered as ``joint_names``, with a clear error on a mismatch."""
    joints = data.get("joints")
    if not isinstance(joints, dict) or not joints:
        raise ForceobsError("friction file needs a non-empty 'joints' table keyed by joint name")
    if joint_names is None:
        return joints
    missing = [n for n in joint_names if n not in joints]
    if missing:
        raise ForceobsError(
            f"friction file has no entry for joints {missing}; it has {sorted(joints)}")
    return {n: joints[n] for n in joint_names}


def _uniform(fc: float, fv: float, velocity_scale: float = 0.0
             ) -> Callable[[Robot], FrictionModel]:
    def make(robot: Robot) -> FrictionModel:
        return CoulombViscous(robot.dof_names, np.full(robot.nv, fc), np.full(robot.nv, fv),
                              velocity_scale=velocity_scale)
    return make


#: Named presets: ``name -> factory(robot)``. Sources are in docs/friction.md.
PRESETS: dict[str, Callable[[Robot], FrictionModel]] = {
    # thesis 001, sec. 3.1.4: Coulomb 3 N m and viscous 3 N m s/rad on every joint. The sign is
    # smoothed over 0.01 rad/s: with an exact sign a joint that sticks between two 1 ms samples
    # holds any friction in [-Fc, Fc], which no sampled observer can see (docs/friction.md).
    "ulna7": _uniform(3.0, 3.0, velocity_scale=0.01),
    "ulna7-exact": _uniform(3.0, 3.0),
    "none": _uniform(0.0, 0.0),
}

#: The robots each preset was identified on or written for (loaded with them by default, see
#: their description files in ``robots/``); an empty tuple: any robot. Loading a preset on
#: another robot warns (``forceobs.ForceobsWarning``): its kinematics and drives differ.
PRESET_ROBOTS: dict[str, tuple[str, ...]] = {
    "ulna7": ("ulna7", "ulna7_flange"),
    "ulna7-exact": ("ulna7", "ulna7_flange"),
    "none": (),
}


def friction_from_dict(data: dict[str, Any], joint_names: Sequence[str] | None = None
                       ) -> FrictionModel:
    """Build any registered friction model from its dictionary (``kind`` picks the class)."""
    kind = data.get("kind", CoulombViscous.kind)
    cls = FrictionModel.registry.get(kind)
    if cls is None:
        kinds = ", ".join(sorted(FrictionModel.registry))
        raise InvalidParameter("kind", kind, f"use one of {kinds}")
    return cls.from_dict(data, joint_names)


def load_friction(spec: str | Path | dict | FrictionModel | None, robot: Robot, *,
                  check_robot: bool = True) -> FrictionModel | None:
    """Friction for ``robot`` from a preset name, a JSON path, a dictionary or a model.

    A preset meant for another robot (:data:`PRESET_ROBOTS`) is loaded with a
    :class:`~forceobs.errors.ForceobsWarning` unless ``check_robot`` is false.

    Raises:
        InvalidParameter: Neither a preset nor an existing JSON file; lists the presets.
        ForceobsError: The file is not valid JSON or misses joints of the robot.
    """
    if spec is None or isinstance(spec, FrictionModel):
        return spec
    if isinstance(spec, dict):
        return friction_from_dict(spec, robot.dof_names)
    key = str(spec)
    if key in PRESETS:
        owners = PRESET_ROBOTS.get(key, ())
        if check_robot and owners and robot.name not in owners:
            import warnings

            from .errors import ForceobsWarning

            warnings.warn(f"friction preset {key!r} belongs to robot {owners[0]!r}, not "
                          f"{robot.name!r}: its kinematics and drives differ; identify this "
                          "robot's friction with `forceobs identify`", ForceobsWarning,
                          stacklevel=2)
        return PRESETS[key](robot)
    path = Path(key).expanduser()
    if not path.is_file():
        raise InvalidParameter("friction", key, f"not a file; use a JSON file or a preset "
                                                f"({', '.join(sorted(PRESETS))})")
    data = read_json_object(path, "friction file")
    try:
        return friction_from_dict(data, robot.dof_names)
    except ForceobsError as exc:
        raise ForceobsError(f"{path}: {exc}") from None

from . import friction_models as _friction_models  # noqa: E402,F401  (registers tanh, stribeck, gaz)
