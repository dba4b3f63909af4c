"""Identification and sensitivity: friction from logs, excitation, online Coulomb adaptation,
and the sensitivity sweeps of the force estimate to model errors (thesis 001, ch. 4).

Friction: :mod:`.friction_id` (linear least squares with intervals, optional base parameters),
:mod:`.nonlinear` (tanh, Stribeck, Gaz with CasADi), :mod:`.momentum_id` (acceleration-free),
:mod:`.online` (adaptive Coulomb from the residual), :mod:`.excitation` (Fourier trajectories).
Inertia: :mod:`.physical_fit` (every link a physical body, log-Cholesky with CasADi),
:mod:`.physical` (projection onto physical bodies), :mod:`.payload` (a load at the tool frame),
:mod:`.validate` (the ghost force on a held-out run).
Sweeps: :mod:`.metrics`, :mod:`.perturb`, :mod:`.superposition`, :mod:`.sweep`, :mod:`.report`,
:mod:`.campaign` (Dask). Heavy optional parts (CasADi, Dask, matplotlib) load on use.
"""

from forceobs.identification.excitation import (
    Excitation,
    FourierTrajectory,
    design_excitation,
    excitation_log,
)
from forceobs.identification.fit import FrictionFit, InertiaFit
from forceobs.identification.friction_id import identify_friction
from forceobs.identification.momentum_id import identify_friction_momentum
from forceobs.identification.online import AdaptiveCoulomb, OnlineCoulombResult, adapt_coulomb

__all__ = [
    "AdaptiveCoulomb",
    "Excitation",
    "FourierTrajectory",
    "FrictionFit",
    "InertiaFit",
    "OnlineCoulombResult",
    "adapt_coulomb",
    "design_excitation",
    "excitation_log",
    "identify_friction",
    "identify_friction_momentum",
]
