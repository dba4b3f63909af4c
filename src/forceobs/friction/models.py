"""Nonlinear joint friction shapes (``tanh``, ``stribeck``, ``gaz``) and their registration.

Convention of :mod:`forceobs.friction.law`: ``tau_f(qd)`` in N m, ``M qdd + C qd + g = tau +
tau_ext - tau_f(qd)``. A :class:`~forceobs.friction.law.FrictionModel` subclass with a ``kind``
registers for :func:`forceobs.load_friction`. Formulas and preset sources: docs/friction.md.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, ClassVar

import numpy as np

from forceobs.checks import per_joint
from forceobs.errors import InvalidParameter
from forceobs.friction.law import (
    CoulombViscous,
    FrictionModel,
    coulomb_viscous_columns,
    coulomb_viscous_law,
    is_unset,
    joint_parameters,
    smooth_sign,
    unset_array,
)


class PerJointModel(FrictionModel):
    """Shared plumbing of models with named per-joint parameter arrays (``PARAMS``)."""

    PARAMS: ClassVar[tuple[str, ...]] = ()
    DEFAULTS: ClassVar[dict[str, float]] = {}
    POSITIVE: ClassVar[tuple[str, ...]] = ()
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ()
    #: Scalar (not per-joint) fields written beside ``joints`` in the JSON file.
    SCALARS: ClassVar[tuple[str, ...]] = ()
    #: The shape ``law(v, *PARAMS, [scalars,] xp=np)`` on numbers or symbols (a staticmethod).
    law: ClassVar[Callable[..., Any]]

    def _check(self) -> None:
        n = len(self.joint_names)
        for name in self.PARAMS:
            value = getattr(self, name)
            if is_unset(value):
                value = self.DEFAULTS.get(name, 0.0)
            setattr(self, name, per_joint(name, value, n))
        for name in self.POSITIVE:
            a = getattr(self, name)
            if (a <= 0).any():
                raise InvalidParameter(name, a.tolist(), "must be > 0 on every joint")

    def params(self) -> dict[str, np.ndarray]:
        """Per-joint parameter arrays by name."""
        return {p: getattr(self, p) for p in self.PARAMS}

    def to_dict(self) -> dict[str, Any]:
        extra = {k: float(getattr(self, k)) for k in self.SCALARS}
        return {"kind": self.kind, **extra,
                "joints": {n: {p: float(getattr(self, p)[i]) for p in self.PARAMS}
                           for i, n in enumerate(self.joint_names)}}

    @classmethod
    def from_dict(cls, data: dict[str, Any], joint_names: Sequence[str] | None = None
                  ) -> FrictionModel:
        if not is_dataclass(cls):
            raise TypeError(f"{cls.__name__} must be a dataclass to load from a dictionary")
        defaults = {f.name: float(f.default) for f in fields(cls)
                    if isinstance(f.default, (int, float))}
        scalars = {s: defaults[s] for s in cls.SCALARS}
        optional = {p: cls.DEFAULTS.get(p, 0.0) for p in cls.PARAMS}  # as before: omitted = 0
        names, kw, sc = joint_parameters(data, joint_names, cls.PARAMS, optional,
                                         nonnegative=cls.NONNEGATIVE, positive=cls.POSITIVE,
                                         scalars=scalars)
        make: Callable[..., FrictionModel] = cls   # each subclass's dataclass __init__
        return make(names, **kw, **sc)


@dataclass
class TanhFriction(PerJointModel):
    """Tanh-smoothed Coulomb + viscous friction with a per-joint smoothing velocity.

    ``tau_f = Fc tanh(qd / vs) + Fv qd + F0``.

    Attributes:
        joint_names: One name per joint (velocity order).
        Fc: Coulomb level in N m, (nv,).
        Fv: Viscous coefficient in N m s/rad, (nv,).
        vs: Smoothing velocity in rad/s, (nv,), > 0.
        F0: Constant offset in N m, (nv,).
    """

    kind: ClassVar[str] = "tanh"
    PARAMS: ClassVar[tuple[str, ...]] = ("Fc", "Fv", "vs", "F0")
    DEFAULTS: ClassVar[dict[str, float]] = {"vs": 0.01, "F0": 0.0}
    POSITIVE: ClassVar[tuple[str, ...]] = ("vs",)
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ("Fc", "Fv")
    joint_names: list[str]
    Fc: np.ndarray
    Fv: np.ndarray
    vs: np.ndarray = field(default_factory=unset_array)
    F0: np.ndarray = field(default_factory=unset_array)

    def __post_init__(self) -> None:
        self._check()

    @staticmethod
    def law(v: Any, Fc: Any, Fv: Any, vs: Any, F0: Any, xp: Any = np) -> Any:
        """:func:`~forceobs.friction.law.coulomb_viscous_law` with ``vs`` per joint (``xp``:
        numpy, or :data:`CASADI_MATH`)."""
        return coulomb_viscous_law(v, Fc, Fv, F0, vs, xp)

    def torque(self, v: np.ndarray) -> np.ndarray:
        return self.law(np.asarray(v, float), self.Fc, self.Fv, self.vs, self.F0)

    def static_level(self) -> np.ndarray:
        return np.abs(self.Fc).copy()


@dataclass
class StribeckFriction(PerJointModel):
    """Stribeck friction: Coulomb level rising to a static level ``Fs`` near zero velocity.

    ``tau_f = (Fc + (Fs - Fc) exp(-|qd / vs|^delta)) s(qd) + Fv qd + F0``, ``s = sign`` or
    ``tanh(qd / velocity_scale)``.

    Attributes:
        Fc, Fs: Coulomb (kinetic) and static (breakaway) levels in N m.
        vs: Stribeck velocity in rad/s, > 0; ``delta``: exponent (2: Gaussian).
        Fv: Viscous coefficient in N m s/rad; ``F0``: constant offset in N m.
        velocity_scale: Smoothing of the sign in rad/s; 0 for the exact sign.
    """

    kind: ClassVar[str] = "stribeck"
    PARAMS: ClassVar[tuple[str, ...]] = ("Fc", "Fs", "vs", "Fv", "F0")
    SCALARS: ClassVar[tuple[str, ...]] = ("delta", "velocity_scale")
    DEFAULTS: ClassVar[dict[str, float]] = {"vs": 0.1, "Fv": 0.0, "F0": 0.0}
    POSITIVE: ClassVar[tuple[str, ...]] = ("vs",)
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ("Fc", "Fs", "Fv")
    joint_names: list[str]
    Fc: np.ndarray
    Fs: np.ndarray
    vs: np.ndarray = field(default_factory=unset_array)
    Fv: np.ndarray = field(default_factory=unset_array)
    F0: np.ndarray = field(default_factory=unset_array)
    delta: float = 2.0
    velocity_scale: float = 0.0

    def __post_init__(self) -> None:
        self._check()
        if not (np.isfinite(self.delta) and self.delta > 0):
            raise InvalidParameter("delta", self.delta, "must be > 0 (2 for the Gaussian shape)")
        if not (np.isfinite(self.velocity_scale) and self.velocity_scale >= 0):
            raise InvalidParameter("velocity_scale", self.velocity_scale, "must be >= 0 rad/s")

    @staticmethod
    def law(v: Any, Fc: Any, Fs: Any, vs: Any, Fv: Any, F0: Any, delta: float = 2.0,
            velocity_scale: float = 0.0, xp: Any = np) -> Any:
        """The shape on numbers or symbols (``xp``: numpy, or :data:`CASADI_MATH`)."""
        s = smooth_sign(v, velocity_scale, xp)
        level = Fc + (Fs - Fc) * xp.exp(-xp.abs(v / vs) ** delta)
        return level * s + Fv * v + F0

    def torque(self, v: np.ndarray) -> np.ndarray:
        return self.law(np.asarray(v, float), self.Fc, self.Fs, self.vs, self.Fv, self.F0,
                        self.delta, self.velocity_scale)

    def static_level(self) -> np.ndarray:
        return np.maximum(np.abs(self.Fc), np.abs(self.Fs))


@dataclass
class GazSigmoid(PerJointModel):
    """The sigmoid joint friction identified for the Franka Emika Panda by Gaz et al. (RA-L 2019).

    ``tau_f = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3))``: zero at rest,
    saturating at about ``+-phi1 / 2`` (no viscous growth), shifted by ``phi3`` in rad/s.

    Attributes:
        joint_names: One name per joint.
        phi1: Amplitude in N m (> 0).
        phi2: Steepness in s/rad (> 0).
        phi3: Velocity shift in rad/s.
    """

    kind: ClassVar[str] = "gaz"
    PARAMS: ClassVar[tuple[str, ...]] = ("phi1", "phi2", "phi3")
    POSITIVE: ClassVar[tuple[str, ...]] = ("phi2",)
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ("phi1",)
    joint_names: list[str]
    phi1: np.ndarray
    phi2: np.ndarray
    phi3: np.ndarray

    def __post_init__(self) -> None:
        self._check()

    @staticmethod
    def law(v: Any, phi1: Any, phi2: Any, phi3: Any, xp: Any = np) -> Any:
        """The shape on numbers or symbols; the logistic function as ``(1 + tanh(x / 2)) / 2``
        (no overflow for large ``phi2 v``)."""
        def sig(x: Any) -> Any:
            return 0.5 * (1.0 + xp.tanh(0.5 * x))
        return phi1 * (sig(phi2 * (v + phi3)) - sig(phi2 * phi3))

    def torque(self, v: np.ndarray) -> np.ndarray:
        return self.law(np.asarray(v, float), self.phi1, self.phi2, self.phi3)

    def static_level(self) -> np.ndarray:
        return 0.5 * np.abs(self.phi1)   # the sigmoid's half range


def gaz_curve(v: np.ndarray, phi1: np.ndarray, phi2: np.ndarray, phi3: np.ndarray) -> np.ndarray:
    """Gaz et al. 2019 friction torque in N m for velocities ``v`` in rad/s (broadcasting)."""
    return GazSigmoid.law(np.asarray(v, float), phi1, phi2, phi3)


class _CasadiMath:
    """The four functions the friction laws use, on CasADi symbols (imported on first use)."""

    def __getattr__(self, name: str) -> Any:
        import casadi as cs

        return {"tanh": cs.tanh, "exp": cs.exp, "sign": cs.sign, "abs": cs.fabs}[name]


#: ``xp`` for the ``law`` functions on CasADi symbols (the nonlinear identifier).
CASADI_MATH = _CasadiMath()

#: The nonlinear shapes by ``kind``.
SHAPE_MODELS: dict[str, type[PerJointModel]] = {}


def bounded_lstsq(A: np.ndarray, y: np.ndarray, n_nonneg: int) -> np.ndarray:
    """``min |A x - y|`` with ``x[:n_nonneg] >= 0`` (the rest free), exactly: the bounded fit of
    every Coulomb-viscous regression (``Fc, Fv >= 0``, ``F0`` free).

    The optimum of this convex problem is the free optimum on one face (a subset of the bounded
    variables held at 0): every face is solved (``2 ** n_nonneg`` small ``lstsq``) and the best
    feasible one kept. Meant for a few bounded columns; no scipy.optimize import.
    """
    best, best_cost = np.zeros(A.shape[1]), np.inf
    for mask in range(2 ** n_nonneg):
        free = [i for i in range(A.shape[1]) if i >= n_nonneg or mask >> i & 1]
        x = np.zeros(A.shape[1])
        if free:
            x[free] = np.linalg.lstsq(A[:, free], y, rcond=None)[0]
        if (x[:n_nonneg] < 0).any():
            continue
        cost = float(np.sum((A @ x - y) ** 2))
        if cost < best_cost:
            best, best_cost = x, cost
    return best


def fit_coulomb_viscous(model: FrictionModel, v_max: np.ndarray, *, v_min: float = 0.0,
                        n: int = 2001, offset: bool = True) -> CoulombViscous:
    """Least-squares Coulomb-viscous(-offset) approximation of any friction curve.

    Minimises ``sum (Fc sign(v) + Fv v + F0 - tau_f(v))^2`` per joint over ``n`` velocities
    uniformly spaced in ``[-v_max, -v_min] U [v_min, v_max]``, with ``Fc, Fv >= 0``.

    Args:
        model: The curve to approximate.
        v_max: Largest velocity per joint in rad/s (e.g. the joint velocity limits), (nv,).
        v_min: Velocities below this magnitude are left out, rad/s.
        n: Grid points per joint.
        offset: Fit the constant ``F0`` too.
    """
    v_max = per_joint("v_max", v_max, len(model.joint_names), bound="> 0", unit="rad/s")
    Fc, Fv, F0 = (np.zeros(len(v_max)) for _ in range(3))
    u = np.linspace(-1.0, 1.0, n)
    for j, vm in enumerate(v_max):
        v = np.sign(u) * (v_min + np.abs(u) * (vm - v_min))
        v = v[np.abs(v) > 0]
        V = np.zeros((len(v), len(v_max)))
        V[:, j] = v
        y = model.torque(V)[:, j]
        sol = bounded_lstsq(coulomb_viscous_columns(v, 0.0, offset), y, 2)
        Fc[j], Fv[j] = sol[0], sol[1]
        F0[j] = sol[2] if offset else 0.0
    return CoulombViscous(list(model.joint_names), Fc, Fv, F0)


# ------------------------------------------------------------------------------- presets

SHAPE_MODELS.update(tanh=TanhFriction, stribeck=StribeckFriction, gaz=GazSigmoid)
