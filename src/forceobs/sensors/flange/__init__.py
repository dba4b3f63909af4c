"""FLANGE estimator: force control through a compliant F/T sensor at the flange (paper 002).

One import for the pieces, each in its own module:

* :mod:`.compliance`: sensor model, deflection <-> wrench (eq. 19-20);
* :mod:`.pose`: displaced TCP, object and desired poses (eq. 4-16, 23-24);
* :mod:`.detect`: point-surface detection and the surface-orientation Kalman filter
  (eq. 17-27);
* :mod:`.inhibit`: inhibition of the evasive motion (eq. 28-30);
* :mod:`.design`: large-scale sensor from two units and three spring pairs (eq. 31-36).

The pressing experiment (figs. 9-12) is :mod:`forceobs.sim.rigs.flange`, its figures
:mod:`forceobs.demos.flange_plots`.
"""

from __future__ import annotations

from forceobs.sensors.flange.compliance import CompliantSensor
from forceobs.sensors.flange.design import (
    LargeSensorDesign,
    design_large_sensor,
    spring_positions,
    spring_stiffness_matrix,
)
from forceobs.sensors.flange.detect import (
    Detection,
    PointSurfaceDetector,
    SurfaceOrientationKF,
    detect_point_surface,
    detector_thresholds,
    predicted_rotation,
    pure_force_map,
    tcp_wrench,
    torque_noise,
)
from forceobs.sensors.flange.inhibit import inhibit_rotation, inhibit_translation, inhibition_weight
from forceobs.sensors.flange.pose import (
    ToolGeometry,
    desired_offset,
    desired_pose,
    desired_pose_eq15,
    desired_pose_point_surface,
    displaced_tcp,
    object_pose,
    tcp_displacement,
    twist_error,
)

__all__ = [
    "CompliantSensor",
    "Detection",
    "LargeSensorDesign",
    "PointSurfaceDetector",
    "SurfaceOrientationKF",
    "ToolGeometry",
    "design_large_sensor",
    "desired_offset",
    "desired_pose",
    "desired_pose_eq15",
    "desired_pose_point_surface",
    "detect_point_surface",
    "detector_thresholds",
    "displaced_tcp",
    "inhibit_rotation",
    "inhibit_translation",
    "inhibition_weight",
    "object_pose",
    "predicted_rotation",
    "pure_force_map",
    "spring_positions",
    "spring_stiffness_matrix",
    "tcp_displacement",
    "tcp_wrench",
    "torque_noise",
    "twist_error",
]
