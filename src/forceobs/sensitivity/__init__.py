"""Sensitivity of the force estimate to model errors (thesis 001, ch. 4): perturb, superposition,
sweep, metrics, report, campaign."""

from forceobs.sensitivity.superposition import Superposition
from forceobs.sensitivity.sweep import SweepResult, SweepSettings, run_sweep

__all__ = [
    "Superposition",
    "SweepResult",
    "SweepSettings",
    "run_sweep",
]
