"""Identification and sensitivity: friction from logs, excitation, online Coulomb adaptation,
and the sensitivity sweeps of the force estimate to model errors (thesis 001, ch. 4).

Friction: :mod:`.friction_id` (linear least squares with intervals, optional base parameters),
:mod:`.nonlinear` (tanh, Stribeck, Gaz with CasADi), :mod:`.momentum_id` (acceleration-free),
:mod:`.online` (adaptive Coulomb from the residual), :mod:`.excitation` (Fourier trajectories).
Sweeps: :mod:`.metrics`, :mod:`.perturb`, :mod:`.superposition`, :mod:`.sweep`, :mod:`.report`,
:mod:`.campaign` (Dask). Heavy optional parts (CasADi, Dask, matplotlib) load on use.
"""

from .excitation import Excitation, FourierTrajectory, design_excitation, excitation_log
from .friction_id import FrictionFit, InertiaFit, identify_friction
from .momentum_id import identify_friction_momentum
from .online import AdaptiveCoulomb, OnlineCoulombResult, adapt_coulomb
from .superposition import Superposition
from .sweep import SweepResult, SweepSettings, run_sweep

__all__ = [
    "AdaptiveCoulomb",
    "Excitation",
    "FourierTrajectory",
    "FrictionFit",
    "InertiaFit",
    "OnlineCoulombResult",
    "Superposition",
    "SweepResult",
    "SweepSettings",
    "adapt_coulomb",
    "design_excitation",
    "excitation_log",
    "identify_friction",
    "identify_friction_momentum",
    "run_sweep",
]
