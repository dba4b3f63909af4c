"""Force observers: the momentum residual observer and the sensor-based estimators."""

from forceobs.observers.momentum import (
    MomentumObserver,
    MomentumTerms,
    filter_residual,
    momentum_increments,
    momentum_residual,
)
from forceobs.observers.wrench import WrenchEstimate, WrenchEstimator, estimate_wrench

__all__ = [
    "MomentumObserver",
    "MomentumTerms",
    "WrenchEstimate",
    "WrenchEstimator",
    "estimate_wrench",
    "filter_residual",
    "momentum_increments",
    "momentum_residual",
]
