"""F/T-sensor utilities: the thesis force plate (001, sec. 3.2) and any wrist or flange sensor.

* :mod:`.plate`: sensor matrix and wrench shift (eq. 3.5-3.11), contact point from a pure force
  (eq. 3.12) on a plate surface, line of action in general;
* :mod:`.bias`: bias from a quiet window and bias-drift check (sec. 3.2.5);
* :mod:`.calibration`: known weights on a grid -> mean-absolute-error tables (Tables 3.3-3.5);
* :mod:`.tool`: tool mass / centre of mass / offsets from static poses, and their compensation;
* :mod:`.compare`: a momentum-observer estimate against an F/T sensor on the same run.
"""

from __future__ import annotations

from forceobs.model.spatial import line_of_action  # general wrench algebra, re-exported here
from forceobs.sensors.ft.bias import BiasEstimate, bias_drift, estimate_bias
from forceobs.sensors.ft.calibration import (
    THESIS_GRID,
    THESIS_MASSES,
    THESIS_TABLES,
    CalibrationRecord,
    calibration_mae,
    calibration_tables,
    format_calibration_table,
    simulate_calibration,
)
from forceobs.sensors.ft.compare import (
    SensorComparison,
    compare_with_sensor,
    plate_readings,
    sensor_wrench_at_frame,
)
from forceobs.sensors.ft.plate import (
    ContactPoints,
    ForcePlate,
    contact_point_on_plane,
    contact_to_sensor,
    sensor_matrix,
    sensor_to_contact,
)
from forceobs.sensors.ft.tool import ToolLoad, compensate_tool_load, identify_tool_load, tool_wrench

__all__ = [
    "THESIS_GRID",
    "THESIS_MASSES",
    "THESIS_TABLES",
    "BiasEstimate",
    "CalibrationRecord",
    "ContactPoints",
    "ForcePlate",
    "SensorComparison",
    "ToolLoad",
    "bias_drift",
    "calibration_mae",
    "calibration_tables",
    "compare_with_sensor",
    "compensate_tool_load",
    "contact_point_on_plane",
    "contact_to_sensor",
    "estimate_bias",
    "format_calibration_table",
    "identify_tool_load",
    "line_of_action",
    "plate_readings",
    "sensor_matrix",
    "sensor_to_contact",
    "sensor_wrench_at_frame",
    "simulate_calibration",
    "tool_wrench",
]
