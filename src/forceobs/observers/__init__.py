"""Force observers: the momentum residual observer and the wrench it means; contact detection
and localization anywhere on the arm are in :mod:`.contact` (the sensor-based estimators in
:mod:`forceobs.sensors`)."""

from forceobs.observers.momentum import (
    MomentumObserver,
    MomentumTerms,
    estimate_residual,
    filter_residual,
    momentum_increments,
)
from forceobs.observers.wrench import WrenchEstimate, WrenchEstimator, estimate_wrench

__all__ = [
    "MomentumObserver",
    "MomentumTerms",
    "WrenchEstimate",
    "WrenchEstimator",
    "estimate_residual",
    "estimate_wrench",
    "filter_residual",
    "momentum_increments",
]
