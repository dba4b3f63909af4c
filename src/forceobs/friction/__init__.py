"""Joint friction: one law for the simulator, the observer and the identifier; the nonlinear
models; presets tied to their robots; files."""

from forceobs.friction.law import CoulombViscous, FrictionModel, friction_from_dict
from forceobs.friction.models import GazSigmoid, StribeckFriction, TanhFriction
from forceobs.friction.presets import PRESETS, load_friction

__all__ = [
    "PRESETS",
    "CoulombViscous",
    "FrictionModel",
    "GazSigmoid",
    "StribeckFriction",
    "TanhFriction",
    "friction_from_dict",
    "load_friction",
]
