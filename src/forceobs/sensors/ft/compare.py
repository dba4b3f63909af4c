"""Compare a momentum-observer estimate with an F/T sensor on the same run (thesis' verification).

The sensor wrench (its own axes, moment about its origin) is brought to the estimate's frame and
reference with the Robot's placements and :mod:`forceobs.model.spatial`, resampled on the estimate's
time axis, and subtracted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter, LogError, require_finite
from forceobs.model.spatial import change_reference, reference_name, transform_wrench

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


@dataclass
class SensorComparison:
    """Estimate and sensor on one time axis, same frame and reference.

    Attributes:
        t: Time (N,), s.
        estimate: Observer estimate (N, k).
        sensor: Sensor wrench in the same frame/reference (N, k).
        error: ``estimate - sensor`` (N, k).
        mae: Mean absolute error per component (k,).
        rmse: Root-mean-square error per component (k,).
        max_abs: Largest absolute error per component (k,).
        frame: Frame name of the estimate.
        reference: Reference (``local_world_aligned``, ...).
    """

    t: np.ndarray
    estimate: np.ndarray
    sensor: np.ndarray
    error: np.ndarray
    mae: np.ndarray
    rmse: np.ndarray
    max_abs: np.ndarray
    frame: str
    reference: str


def sensor_wrench_at_frame(robot: Robot, q: np.ndarray, sensor_wrench: np.ndarray, *,
                           frame: str | None = None, sensor_frame: str | None = None,
                           sensor_placement: pin.SE3 | None = None,
                           reference: str = "local_world_aligned") -> np.ndarray:
    """Sensor wrenches (N, 6) expressed at ``frame`` of the robot in ``reference``.

    Args:
        q: Configurations (N, nq).
        sensor_wrench: Readings (N, 6) in sensor axes, moment about the sensor origin.
        frame: Target frame (default: the robot's tool frame).
        sensor_frame: The sensor's frame on the robot (wrist/flange sensor), or
        sensor_placement: The sensor's fixed world placement (force plate).
        reference: ``world``, ``local`` or ``local_world_aligned``.
    """
    Q = np.atleast_2d(np.asarray(q, float))
    W = np.atleast_2d(np.asarray(sensor_wrench, float))
    if len(Q) != len(W):
        raise LogError(f"{len(W)} sensor rows for {len(Q)} configurations", column="sensor_wrench")
    if (sensor_frame is None) == (sensor_placement is None):
        raise InvalidParameter("sensor_frame", sensor_frame,
                               "give exactly one of sensor_frame (on the robot) or "
                               "sensor_placement (fixed in the world)")
    pF, RF = robot.dynamics.frame_placement_batch(Q, frame)
    if sensor_frame is not None:
        pS, RS = robot.dynamics.frame_placement_batch(Q, sensor_frame)
    else:
        assert sensor_placement is not None
        pS = np.broadcast_to(sensor_placement.translation, pF.shape)
        RS = np.broadcast_to(sensor_placement.rotation, RF.shape)
    w = transform_wrench(W, (RS, pS - pF))           # world axes at the frame origin
    return change_reference(w, RF, pF, "local_world_aligned", reference)


def compare_with_sensor(robot: Robot, q: np.ndarray, estimate: np.ndarray,
                        sensor_wrench: np.ndarray, *, t: np.ndarray | None = None,
                        t_sensor: np.ndarray | None = None, frame: str | None = None,
                        sensor_frame: str | None = None, sensor_placement: pin.SE3 | None = None,
                        reference: str = "local_world_aligned", sign: float = 1.0
                        ) -> SensorComparison:
    """Aligned errors of an observer estimate against an F/T sensor.

    Args:
        q: Configurations (N, nq) of the estimate's samples.
        estimate: Force (N, 3) or wrench (N, 6) at ``frame`` (default tool frame) in ``reference``.
        sensor_wrench: Sensor readings (M, 6), sensor axes; bias and tool already removed.
        t, t_sensor: Estimate (N,) and sensor (M,) times; ``None``: the same samples.
        sensor_frame: The sensor's frame on the robot, or ``sensor_placement``: its fixed world
            placement (force plate).
        sign: ``-1`` when the sensor measures the reaction (a force plate under the tool).
    """
    E = np.atleast_2d(np.asarray(estimate, float))
    S = np.atleast_2d(np.asarray(sensor_wrench, float))
    Q = np.atleast_2d(np.asarray(q, float))
    if E.shape[1] not in (3, 6):
        raise InvalidParameter("estimate", E.shape, "needs 3 (force) or 6 (wrench) columns")
    if len(E) != len(Q):
        raise LogError(f"{len(E)} estimate rows for {len(Q)} configurations", column="estimate")
    if t_sensor is not None:
        if t is None:
            raise InvalidParameter("t", None, "give the estimate's time when t_sensor is given")
        ts = np.asarray(t_sensor, float)
        te = np.asarray(t, float)
        if len(ts) != len(S):
            raise LogError(f"{len(S)} sensor rows for {len(ts)} times", column="t_sensor")
        if len(te) != len(E):
            raise LogError(f"{len(te)} times for {len(E)} estimate rows", column="t")
        require_finite("t_sensor", ts)
        if len(ts) > 1 and not (np.diff(ts) > 0).all():
            raise LogError("time must increase (the sensor is interpolated on it); sort the "
                           "samples or drop repeated ones", column="t_sensor",
                           row=int(np.argmax(np.diff(ts) <= 0)) + 1)
        if te[0] < ts[0] - 1e-9 or te[-1] > ts[-1] + 1e-9:
            raise InvalidParameter("t_sensor", (float(ts[0]), float(ts[-1])),
                                   f"does not cover the estimate's [{te[0]:g}, {te[-1]:g}] s")
        S = np.column_stack([np.interp(te, ts, S[:, j]) for j in range(6)])
    elif len(S) != len(E):
        raise LogError(f"{len(S)} sensor rows for {len(E)} estimate rows; pass t and t_sensor",
                       column="sensor_wrench")
    tt = np.arange(len(E), dtype=float) if t is None else np.asarray(t, float)
    Sw = sign * sensor_wrench_at_frame(robot, Q, S, frame=frame, sensor_frame=sensor_frame,
                                       sensor_placement=sensor_placement, reference=reference)
    Sw = Sw[:, :E.shape[1]]
    err = E - Sw
    fname = robot.model.frames[robot.frame_id(frame)].name
    return SensorComparison(tt, E, Sw, err, np.mean(np.abs(err), axis=0),
                            np.sqrt(np.mean(err**2, axis=0)), np.max(np.abs(err), axis=0),
                            fname, reference_name(reference))


def plate_readings(robot: Robot, q: np.ndarray, wrench: np.ndarray, plate_placement: pin.SE3, *,
                   frame: str | None = None, rng: np.random.Generator | None = None,
                   noise: np.ndarray | None = None, bias: np.ndarray | None = None) -> np.ndarray:
    """What a force plate under the tool reads for a known contact wrench on the robot.

    The plate feels the reaction ``-w``, in plate axes about its sensor origin.

    Args:
        wrench: Contact wrench on the robot (N, 6), world axes at ``frame``'s origin (default:
            the tool frame; a simulated log's ``log.wrench``).
        plate_placement: World placement of the plate's sensor frame.
        rng: Generator for ``noise`` (needed when ``noise`` is given).
        noise, bias: White-noise standard deviations and constant bias (6,), N and N m.
    """
    W = np.atleast_2d(np.asarray(wrench, float))
    pF, _ = robot.dynamics.frame_placement_batch(np.atleast_2d(q), frame)
    if len(pF) != len(W):
        raise LogError(f"{len(W)} wrench rows for {len(pF)} configurations", column="wrench")
    R = plate_placement.rotation
    out = transform_wrench(-W, (np.broadcast_to(R.T, (len(W), 3, 3)),
                                (pF - plate_placement.translation) @ R))
    if noise is not None:
        if rng is None:
            raise InvalidParameter("rng", None, "pass a seeded numpy Generator with noise=")
        out = out + rng.standard_normal(out.shape) * np.asarray(noise, float)
    if bias is not None:
        out = out + np.asarray(bias, float)
    return out
