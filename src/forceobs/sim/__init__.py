"""Wiping-task simulator: ground truth for every observer (thesis 001, chapters 3-4).

``simulate(robot, "wipe1")`` returns a :class:`~forceobs.JointLog` with the measured signals and
the true contact wrench, ``tau_ext``, contact flag and task phase.
"""

from __future__ import annotations

from forceobs.model.kinematics import solve_ik
from forceobs.sim.contact import Table
from forceobs.sim.control import ComputedTorque
from forceobs.sim.ik import plan_reference
from forceobs.sim.integrate import INTEGRATORS, Plant
from forceobs.sim.noise import NOISE_PRESETS, Noise, parse_noise
from forceobs.sim.setup import robot_setup, start_posture
from forceobs.sim.simulate import (
    SimResult,
    default_table,
    run_simulation,
    simulate,
    simulate_reference,
)
from forceobs.sim.trajectory import (
    BUILTIN_TASKS,
    PHASES,
    Reference,
    WipingTask,
    builtin_task,
    min_jerk,
)

__all__ = [
    "BUILTIN_TASKS",
    "INTEGRATORS",
    "NOISE_PRESETS",
    "PHASES",
    "ComputedTorque",
    "Noise",
    "Plant",
    "Reference",
    "SimResult",
    "Table",
    "WipingTask",
    "builtin_task",
    "default_table",
    "min_jerk",
    "parse_noise",
    "plan_reference",
    "robot_setup",
    "run_simulation",
    "simulate",
    "simulate_reference",
    "solve_ik",
    "start_posture",
]
