"""Joint friction: the Coulomb-viscous law, its regressor, the model classes and their files.

Convention (docs/design.md, docs/friction.md): friction dissipates,
``M qdd + C qd + g = tau + tau_ext - tau_f(qd)`` with ``tau_f = Fc s(qd) + Fv qd + F0``
(thesis 001, eq. 3.4), ``s = sign`` or ``tanh(qd / v_s)`` (:func:`smooth_sign`). Models are
looked up by ``kind`` in JSON files keyed by joint name.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from forceobs.checks import per_joint
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.io.files import write_text_atomic


def smooth_sign(v: Any, velocity_scale: Any, xp: Any = np) -> Any:
    """``sign(v)``, or ``tanh(v / velocity_scale)`` where ``velocity_scale > 0`` (rad/s).

    ``velocity_scale``: one number, or one per joint (0 on a joint: its exact sign). ``xp``:
    numpy, or the CasADi functions of :data:`forceobs.friction.models.CASADI_MATH` (a symbolic
    scale is smoothed).
    """
    if xp is not np:
        numeric = isinstance(velocity_scale, (int, float, np.number))
        return xp.sign(v) if numeric and not velocity_scale > 0 else xp.tanh(v / velocity_scale)
    v = np.asarray(v, float)
    if isinstance(velocity_scale, (int, float)) or np.ndim(velocity_scale) == 0:
        return np.tanh(v / velocity_scale) if velocity_scale > 0 else np.sign(v)
    vs = np.asarray(velocity_scale, float)
    on = vs > 0
    return np.where(on, np.tanh(v / np.where(on, vs, 1.0)), np.sign(v))


def coulomb_viscous_law(v: Any, Fc: Any, Fv: Any, F0: Any = None, velocity_scale: Any = 0.0,
                        xp: Any = np) -> Any:
    """``tau_f = Fc s(v) + Fv v + F0`` in N m (:func:`smooth_sign`; ``F0=None``: no offset), on
    numbers or symbols: the one law of :class:`CoulombViscous` and
    :class:`~forceobs.friction.models.TanhFriction`."""
    tau = Fc * smooth_sign(v, velocity_scale, xp) + Fv * v
    return tau if F0 is None else tau + F0


def coulomb_viscous_columns(v: np.ndarray, velocity_scale: float = 0.0, offset: bool = True
                            ) -> np.ndarray:
    """The regressor of :func:`coulomb_viscous_law`, linear in ``(Fc, Fv[, F0])``.

    ``v (N,)`` (one joint) gives ``(N, p)`` with columns ``s(v), v[, 1]``; ``v (N, nv)`` gives
    the block-diagonal ``(N, nv, nv p)``: row ``(k, j)`` holds joint ``j``'s columns at
    ``j p .. j p + p - 1`` (parameters ordered joint by joint).
    """
    v = np.asarray(v, float)
    cols = [smooth_sign(v, velocity_scale), v] + ([np.ones_like(v)] if offset else [])
    if v.ndim == 1:
        return np.column_stack(cols)
    n, nv = v.shape
    p = len(cols)
    out = np.zeros((n, nv, nv * p))
    for j in range(nv):
        for c, col in enumerate(cols):
            out[:, j, j * p + c] = col[:, j]
    return out


_UNSET = np.empty(0)
_UNSET.flags.writeable = False


def unset_array() -> np.ndarray:
    """Default of an optional per-joint array field: a marker that :func:`is_unset` recognises
    (by identity, so an explicit empty array is still checked as a value). ``None`` is accepted
    as "not given" as well."""
    return _UNSET


def is_unset(value: object) -> bool:
    """Whether an optional per-joint array field was left at its default (or given as None)."""
    return value is None or value is _UNSET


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

    def static_level(self) -> np.ndarray:
        """Half-width in N m of the friction a joint at rest may hold (the breakaway level),
        per joint: at standstill the static friction lies anywhere in ``tau_f(0) +- level``.

        The default is half the model's jump across zero velocity; models override it with
        their Coulomb (or Stribeck static) parameter.
        """
        v = np.full(len(self.joint_names), 1e-3)
        return 0.5 * np.abs(self.torque(v) - self.torque(-v))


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
    F0: np.ndarray = field(default_factory=unset_array)
    velocity_scale: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        self.Fc = per_joint("Fc", self.Fc, n)
        self.Fv = per_joint("Fv", self.Fv, n)
        self.F0 = np.zeros(n) if is_unset(self.F0) else per_joint("F0", self.F0, n)
        if self.velocity_scale < 0 or not np.isfinite(self.velocity_scale):
            raise InvalidParameter("velocity_scale", self.velocity_scale,
                                   "must be >= 0 rad/s (0 = exact sign)")

    def sign(self, v: np.ndarray) -> np.ndarray:
        """``s(v)``: :func:`smooth_sign` with this model's ``velocity_scale``."""
        return smooth_sign(v, self.velocity_scale)

    def torque(self, v: np.ndarray) -> np.ndarray:
        return coulomb_viscous_law(np.asarray(v, float), self.Fc, self.Fv, self.F0,
                                   self.velocity_scale)

    def static_level(self) -> np.ndarray:
        return np.abs(self.Fc).copy()

    def dissipative(self) -> Callable[[np.ndarray], np.ndarray]:
        """``v -> Fc s(v) + Fv v`` (no offset): :func:`coulomb_viscous_law` with the parameters
        bound once, for the simulator's inner loop."""
        Fc, Fv, vs, law = self.Fc.copy(), self.Fv.copy(), float(self.velocity_scale), \
            coulomb_viscous_law
        return lambda v: law(v, Fc, Fv, None, vs)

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
        names, p, s = joint_parameters(data, joint_names, ("Fc", "Fv", "F0"),
                                       {"Fc": 0.0, "Fv": 0.0, "F0": 0.0}, nonnegative=("Fc", "Fv"),
                                       scalars={"velocity_scale": 0.0})
        return cls(names, p["Fc"], p["Fv"], p["F0"], s["velocity_scale"])


class Deadband(FrictionModel):
    """A friction model that compensates nothing velocity-dependent while the arm rests.

    The arm rests when every joint is inside its band, ``|qd_j| < deadband_j``: Coulomb friction
    is then undefined (each joint sticks and holds any torque in ``tau_f(0) +- Fc``), the torque
    is the base model's ``tau_f(0)`` (its offset F0), and :meth:`uncertainty` gives the
    ``+- level`` the residual cannot be blamed for. While any joint moves, every joint keeps the
    base model's compensation (a joint creeping inside its band is moving); a slow joint then
    carries ``level + |tau_f(qd) - tau_f(0)|``, what separates the compensation from any torque
    it could hold if it stuck. ``deadband`` in rad/s, one value or one per joint.
    """

    kind: ClassVar[str] = "deadband"
    base: FrictionModel
    deadband: np.ndarray

    def __init__(self, base: FrictionModel, deadband: float | np.ndarray) -> None:
        if isinstance(base, Deadband):
            base = base.base
        self.base = base
        self.joint_names = list(base.joint_names)
        n = len(self.joint_names)
        self.deadband = per_joint("deadband", deadband, n, bound=">= 0", hint=f"give one or {n} "
                                  "velocities >= 0 in rad/s (0 = off)")
        self._rest = base.torque(np.zeros(n))
        self._level = base.static_level()

    def __repr__(self) -> str:
        return f"Deadband({self.base!r}, deadband={self.deadband.tolist()})"

    def slow(self, v: np.ndarray) -> np.ndarray:
        """Where a joint is inside its band, boolean like ``v`` (the arm may still move)."""
        return np.abs(np.asarray(v, float)) < self.deadband

    def inside(self, v: np.ndarray) -> np.ndarray:
        """Where a joint is at standstill (the whole arm inside its bands), boolean like ``v``."""
        slow = self.slow(v)
        return slow & slow.all(axis=-1, keepdims=True)

    def torque(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, float)
        return np.where(self.inside(v), self._rest, self.base.torque(v))

    def uncertainty(self, v: np.ndarray) -> np.ndarray:
        """``+-`` half-width in N m of the friction the model cannot know, like ``v``: for a
        joint inside its band the static level plus the distance of the compensation from
        ``tau_f(0)`` (0 while the arm rests), 0 outside the band."""
        v = np.asarray(v, float)
        gap = np.abs(self.torque(v) - self._rest)
        return np.where(self.slow(v), self._level + gap, 0.0)

    def static_level(self) -> np.ndarray:
        return self._level.copy()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind,
                "deadband": {n: float(b) for n, b in zip(self.joint_names, self.deadband,
                                                         strict=True)},
                "model": self.base.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any], joint_names: Sequence[str] | None = None
                  ) -> Deadband:
        inner = data.get("model")
        if not isinstance(inner, dict):
            raise ForceobsError("a deadband friction file needs a 'model' table (the friction "
                                "model outside the band)")
        for key in data:
            if key not in ("kind", "model", "deadband"):
                raise _unknown_key(str(key), ["kind", "model", "deadband"], "deadband friction")
        base = friction_from_dict(inner, joint_names)
        band = data.get("deadband", 0.0)
        if isinstance(band, dict):
            missing = [n for n in base.joint_names if n not in band]
            if missing:
                raise ForceobsError(f"deadband has no entry for joints {missing}")
            band = [_number(band[n], f"deadband of joint {n!r}", "deadband")
                    for n in base.joint_names]
        elif isinstance(band, list):
            band = [_number(b, "deadband", "deadband") for b in band]
        else:
            band = _number(band, "deadband friction", "deadband")
        return cls(base, band)


def with_deadband(friction: FrictionModel | None, deadband: float | np.ndarray | None
                  ) -> FrictionModel | None:
    """``friction`` without compensation inside ``deadband`` (rad/s); unchanged for 0/None."""
    if friction is None or deadband is None or not np.any(np.asarray(deadband, float) != 0):
        if deadband is not None and np.any(np.asarray(deadband, float) < 0):
            raise InvalidParameter("deadband", deadband, "must be >= 0 rad/s (0 = off)")
        return friction
    return Deadband(friction, deadband)


#: Top-level keys of a friction file besides the model's scalars (``identification`` is written
#: by ``forceobs identify`` and ignored on load).
FILE_KEYS = ("kind", "joints", "identification")


def _number(value: Any, where: str, key: str) -> float:
    """``value`` as a finite float, or a one-line error naming the joint/place and the key."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ForceobsError(f"{where}: {key!r} is {value!r}, not a number; give a number "
                            f"(e.g. \"{key}\": 0.5)")
    x = float(value)
    if not np.isfinite(x):
        raise ForceobsError(f"{where}: {key!r} is {value!r}; give a finite number")
    return x


def _unknown_key(key: str, known: Sequence[str], where: str) -> ForceobsError:
    import difflib

    close = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
    close = close or [k for k in known if k.lower() == key.lower()]
    hint = f"did you mean {close[0]!r}? " if close else ""
    return ForceobsError(f"{where}: unknown key {key!r}; {hint}keys are {', '.join(known)}")


def joint_parameters(data: Any, joint_names: Sequence[str] | None, params: Sequence[str],
                     defaults: dict[str, float], *, nonnegative: Sequence[str] = (),
                     positive: Sequence[str] = (), scalars: dict[str, float] | None = None
                     ) -> tuple[list[str], dict[str, np.ndarray], dict[str, float]]:
    """Validated per-joint parameters and scalars of a friction dictionary.

    Each problem is one line naming the joint and the key (not an object, not finite, negative
    ``nonnegative``, misspelt with the closest valid key, missing without a default).

    Args:
        data: ``{"kind": ..., "joints": {name: {param: value}}}``.
        joint_names: Order (and required set) of the joints, or ``None`` for the file's order.
        defaults: Values of optional parameters; the others are required.
        nonnegative, positive: Parameters that must be >= 0 (friction dissipates), > 0.
        scalars: Top-level numbers with their defaults (``velocity_scale``: >= 0).

    Returns:
        Joint names, ``{param: (nv,) array}``, ``{scalar: value}``.
    """
    scalars = dict(scalars or {})
    if not isinstance(data, dict):
        raise ForceobsError(f"a friction model is a JSON object, got {type(data).__name__}")
    top = (*FILE_KEYS, *scalars)
    for key in data:
        if key not in top:
            raise _unknown_key(str(key), top, "top level")
    joints = joints_table(data, joint_names)
    values: dict[str, list[float]] = {p: [] for p in params}
    for name, entry in joints.items():
        where = f"joint {name!r}"
        if not isinstance(entry, dict):
            raise ForceobsError(f"{where}: the entry is a {type(entry).__name__} "
                                f"({entry!r}); give an object like {{\"{params[0]}\": 1.0}}")
        for key in entry:
            if key not in params:
                raise _unknown_key(str(key), params, where)
        for p in params:
            if p in entry:
                x = _number(entry[p], where, p)
            elif p in defaults:
                x = float(defaults[p])
            else:
                raise ForceobsError(f"{where}: no {p!r}; give it (keys are {', '.join(params)})")
            if p in nonnegative and x < 0:
                raise ForceobsError(f"{where}: {p!r} is {x:g} < 0; friction dissipates, give a "
                                    "value >= 0")
            if p in positive and x <= 0:
                raise ForceobsError(f"{where}: {p!r} is {x:g}; give a value > 0")
            values[p].append(x)
    out_s: dict[str, float] = {}
    for key, default in scalars.items():
        x = _number(data[key], "top level", key) if key in data else float(default)
        if key == "velocity_scale" and x < 0:
            raise ForceobsError(f"top level: 'velocity_scale' is {x:g}; give a value >= 0 "
                                "rad/s (0 = exact sign)")
        out_s[key] = x
    return list(joints), {p: np.array(v, float) for p, v in values.items()}, out_s


def joints_table(data: dict[str, Any], joint_names: Sequence[str] | None) -> dict[str, dict]:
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


def friction_from_dict(data: dict[str, Any], joint_names: Sequence[str] | None = None
                       ) -> FrictionModel:
    """Build any registered friction model from its dictionary (``kind`` picks the class)."""
    kind = data.get("kind", CoulombViscous.kind)
    if not isinstance(kind, str):
        kinds = ", ".join(sorted(FrictionModel.registry))
        raise InvalidParameter("kind", kind, f"give one of {kinds}")
    cls = FrictionModel.registry.get(kind)
    if cls is None:
        kinds = ", ".join(sorted(FrictionModel.registry))
        raise InvalidParameter("kind", kind, f"use one of {kinds}")
    return cls.from_dict(data, joint_names)


