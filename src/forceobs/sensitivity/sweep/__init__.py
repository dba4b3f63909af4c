"""Sensitivity sweeps (thesis 001, ch. 4): the force estimate's error (eq. 4.3-4.5) when the
observer's model is wrong, level by level, per joint and on all joints; linear parameters by
superposition, the rest by re-running. :mod:`.settings` (what a study is), :mod:`.cache` (ground
truth, resume), :mod:`.results` (what it finds), :mod:`.run` (how it runs). docs/sweep.md.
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
