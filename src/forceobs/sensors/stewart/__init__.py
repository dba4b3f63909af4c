"""Stewart-platform estimator (paper 003): force vector and contact point from the position
errors of the six pneumatic legs, with the platform as a Pinocchio robot model.

Modules: :mod:`.platform` (kinematics, leg Jacobian from frame Jacobians), :mod:`.centre`
(compliance centre), :mod:`.pneumatic` (leg and position control, eq. 1-5), :mod:`.impedance`
(leg impedance, eq. 17, and its identification), :mod:`.estimate` (wrench estimate, eq. 6-10),
:mod:`.contact` (contact point on the shell, eq. 11-16); figs. 7-9: :mod:`forceobs.demos.stewart`.
See docs/stewart.md.
"""

from forceobs.sensors.stewart.centre import ComplianceCentre, compliance_centre
from forceobs.sensors.stewart.contact import (
    PullWarning,
    ShellContact,
    estimate_shell_contact,
    estimate_shell_contact_free,
    estimate_shell_contact_normal,
    shell_point,
)
from forceobs.sensors.stewart.estimate import (
    StewartEstimate,
    StewartRun,
    StewartSample,
    StewartStream,
    estimate_stewart_wrench,
    simulate_stewart,
)
from forceobs.sensors.stewart.impedance import (
    ImpedanceFit,
    LegImpedance,
    RationalImpedance,
    identify_impedance,
    impedance_experiment,
    target_filter,
    target_response,
)
from forceobs.sensors.stewart.platform import LegState, PlatformPose, SingularPose, StewartPlatform
from forceobs.sensors.stewart.pneumatic import LegParameters, PneumaticLegs, simulate_legs

__all__ = [
    "ComplianceCentre",
    "ImpedanceFit",
    "LegImpedance",
    "LegParameters",
    "LegState",
    "PlatformPose",
    "PneumaticLegs",
    "PullWarning",
    "RationalImpedance",
    "ShellContact",
    "SingularPose",
    "StewartEstimate",
    "StewartPlatform",
    "StewartRun",
    "StewartSample",
    "StewartStream",
    "compliance_centre",
    "estimate_stewart_wrench",
    "identify_impedance",
    "impedance_experiment",
    "estimate_shell_contact",
    "estimate_shell_contact_free",
    "estimate_shell_contact_normal",
    "shell_point",
    "simulate_legs",
    "simulate_stewart",
    "target_filter",
    "target_response",
]
