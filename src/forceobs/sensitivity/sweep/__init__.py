"""Sensitivity sweeps: how wrong the force estimate gets when the observer's model is wrong.

The study of thesis 001, ch. 4, on any robot with a tool frame: simulate the true robot along a
trajectory once (ground truth), then run the momentum observer with a perturbed model at each
level of each parameter, one joint at a time and on all joints at once, and measure the error of
the contact-force estimate (eq. 4.3-4.5). Linear parameters are evaluated by superposition
(:mod:`..superposition`), the contact-frame offset and ``exact_rerun`` by re-running the observer.

Products (see :func:`run_sweep`): the ideal case (Tables 4.1, 4.2), per level metrics, the
sensitivity S (slope of MAE/RMSE against the size of the uncertainty, with its fit quality) per
target, parameter and axis, and the all-joint uncertainty at which MAPE reaches 10 % per axis.

Modules: :mod:`.settings` (what a study is), :mod:`.cache` (ground truth and resume),
:mod:`.results` (what it finds), :mod:`.run` (how it runs).
"""

from __future__ import annotations

from forceobs.sensitivity.sweep.cache import (
    RUNNING_FILE,
    SETTINGS_FILE,
    check_resume,
    ground_truth,
    newest_matching,
    settings_difference,
    simulate_ground_truth,
    stored_settings,
    stored_studies,
    trajectory_name,
)
from forceobs.sensitivity.sweep.results import (
    IdealCase,
    ParameterResult,
    SweepResult,
    TrajectoryResult,
)
from forceobs.sensitivity.sweep.run import ideal_case, run_sweep, sweep_parameter
from forceobs.sensitivity.sweep.settings import (
    AXES,
    DEFAULT_LEVELS,
    SweepSettings,
    content_keys,
    digest,
    parse_levels,
)

__all__ = [
    "AXES",
    "DEFAULT_LEVELS",
    "RUNNING_FILE",
    "SETTINGS_FILE",
    "IdealCase",
    "ParameterResult",
    "SweepResult",
    "SweepSettings",
    "TrajectoryResult",
    "check_resume",
    "content_keys",
    "digest",
    "ground_truth",
    "ideal_case",
    "newest_matching",
    "parse_levels",
    "run_sweep",
    "settings_difference",
    "simulate_ground_truth",
    "stored_settings",
    "stored_studies",
    "sweep_parameter",
    "trajectory_name",
]
