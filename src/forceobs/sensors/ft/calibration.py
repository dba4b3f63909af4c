"""Force-plate calibration with known weights on a grid (thesis 001, sec. 3.2.5, Tables 3.3-3.5).

Each record lasts 20 s at 100 Hz: 0-8 s unloaded (bias), 8-12 s the weight is placed and the
vibrations die out, 12-20 s the error is measured as the mean absolute error (eq. 3.17)
``E_m = 1/n sum |e(t)|`` of the bias-corrected contact force against the weight's force.
The grid has 9 positions 10 cm apart (fig. 3.15), numbered row by row here (the figure is not
in the text).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.sensors.ft.bias import check_wrench_series, estimate_bias
from forceobs.sensors.ft.plate import ForcePlate

G = 9.81
#: The 9 calibration positions (x, y) in m, plate axes, 10 cm apart, numbered row by row.
THESIS_GRID = np.array([(x, y) for y in (0.1, 0.0, -0.1) for x in (-0.1, 0.0, 0.1)])
#: The three calibration weights of the thesis, kg.
THESIS_MASSES = (0.0135, 0.4998, 2.005)
#: Tables 3.3-3.5: MAE (N) of cf_x, cf_y, cf_z (rows) at positions 1-9 (columns), by mass.
THESIS_TABLES = {
    0.0135: np.array([
        [0.0103, 0.0112, 0.0155, 0.0216, 0.0599, 0.0306, 0.0294, 0.0116, 0.0210],
        [0.0087, 0.0100, 0.0152, 0.0200, 0.0416, 0.0116, 0.0079, 0.0254, 0.0275],
        [0.0167, 0.0282, 0.0295, 0.0240, 0.0189, 0.0405, 0.0412, 0.0395, 0.0276]]),
    0.4998: np.array([
        [0.1035, 0.0261, 0.0245, 0.0667, 0.0154, 0.0716, 0.0147, 0.0769, 0.1474],
        [0.1054, 0.1136, 0.0959, 0.0246, 0.0111, 0.0119, 0.0769, 0.0959, 0.1230],
        [0.0175, 0.0210, 0.0179, 0.0210, 0.0180, 0.0214, 0.0254, 0.0195, 0.0180]]),
    2.005: np.array([
        [0.3655, 0.1422, 0.0947, 0.1567, 0.0736, 0.2957, 0.0296, 0.2416, 0.4543],
        [0.3295, 0.3824, 0.3484, 0.0514, 0.0294, 0.0344, 0.3677, 0.3792, 0.3717],
        [0.0591, 0.0195, 0.0617, 0.0275, 0.0411, 0.0194, 0.0683, 0.0475, 0.0316]]),
}
#: Typical bias of the thesis plate (N, N m): the -28.3 N is the top plate's weight.
THESIS_BIAS = np.array([-0.0679, -1.2069, -28.3432, -0.3026, -0.0295, -0.0855])


@dataclass
class CalibrationRecord:
    """One weight at one grid position.

    Attributes:
        t: Time (N,), s.
        wrench: Sensor readings (N, 6), N and N m.
        mass: The weight, kg.
        position: Grid position (x, y) in m, plate axes.
        index: Position number (1-based).
    """

    t: np.ndarray
    wrench: np.ndarray
    mass: float
    position: np.ndarray
    index: int


#: Default windows (s) of a calibration record: unloaded (bias) and loaded (measured).
BIAS_WINDOW = (0.0, 8.0)
MEASURE_WINDOW = (12.0, 20.0)


def calibration_mae(t: np.ndarray, wrench: np.ndarray, true_force: ArrayLike, *,
                    bias_window: tuple[float, float] = BIAS_WINDOW,
                    measure_window: tuple[float, float] = MEASURE_WINDOW) -> np.ndarray:
    """MAE (eq. 3.17) of the bias-corrected force (3,) against the true contact force (3,), N."""
    t, w = check_wrench_series(t, wrench)
    bias = estimate_bias(t, w, bias_window[0], bias_window[1] - bias_window[0])
    sel = (t >= measure_window[0]) & (t <= measure_window[1])
    if sel.sum() < 2:
        raise InvalidParameter("measure_window", measure_window,
                               "holds fewer than 2 samples; check the record's time axis")
    e = bias.remove(w[sel])[:, :3] - np.asarray(true_force, float).reshape(3)
    return np.mean(np.abs(e), axis=0)


def simulate_calibration(plate: ForcePlate, rng: np.random.Generator, *,
                         masses: Sequence[float] = THESIS_MASSES,
                         grid: np.ndarray = THESIS_GRID, rate: float = 100.0,
                         duration: float = 20.0, place_time: float = 8.0,
                         noise: Sequence[float] = (0.01, 0.01, 0.015, 5e-4, 5e-4, 5e-4),
                         bias: np.ndarray = THESIS_BIAS, bias_drift: float = 0.0,
                         crosstalk: np.ndarray | None = None) -> list[CalibrationRecord]:
    """Synthetic calibration records: each weight on each grid position, placed at ``place_time``.

    Reading ``bias + drift t + X A^-1 c_w + noise`` plus a damped vibration after the placement;
    ``X`` an optional 6x6 crosstalk (a sensor needing recalibration: the thesis' growing ``cf_x``,
    ``cf_y`` errors). Units: masses kg, grid (k, 2) m, rate Hz, times s, noise (6,) N and N m,
    ``bias_drift`` of ``f_z`` N/s.
    """
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    X = np.eye(6) if crosstalk is None else np.asarray(crosstalk, float)
    recs = []
    for m in masses:
        for i, (x, y) in enumerate(np.asarray(grid, float)):
            f = np.array([0.0, 0.0, -m * G])
            loaded = (t >= place_time)[:, None]
            ring = np.where(t >= place_time, np.exp(-(t - place_time) / 0.4)
                            * np.sin(2 * np.pi * 12 * (t - place_time)), 0.0)
            reading = plate.contact_wrench_to_sensor(f, [x, y])[0]
            w = reading @ X.T * loaded * (1.0 + 0.3 * ring[:, None])
            w = w + np.asarray(bias, float) + np.outer(t, [0, 0, bias_drift, 0, 0, 0])
            w = w + rng.standard_normal(w.shape) * np.asarray(noise, float)
            recs.append(CalibrationRecord(t, w, float(m), np.array([x, y]), i + 1))
    return recs


def calibration_tables(records: Sequence[CalibrationRecord], *,
                       bias_window: tuple[float, float] = BIAS_WINDOW,
                       measure_window: tuple[float, float] = MEASURE_WINDOW
                       ) -> dict[float, np.ndarray]:
    """MAE tables ``{mass: (3, positions)}`` (rows cf_x, cf_y, cf_z), like Tables 3.3-3.5.

    ``bias_window`` and ``measure_window`` (s) are those of :func:`calibration_mae`.
    """
    if not records:
        raise InvalidParameter("records", [], "give at least one calibration record")
    npos = max(r.index for r in records)
    out: dict[float, np.ndarray] = {}
    for r in records:
        tab = out.setdefault(r.mass, np.full((3, npos), np.nan))
        tab[:, r.index - 1] = calibration_mae(r.t, r.wrench, [0.0, 0.0, -r.mass * G],
                                              bias_window=bias_window,
                                              measure_window=measure_window)
    return out


def format_calibration_table(table: np.ndarray, mass: float, reference: np.ndarray | None = None
                             ) -> str:
    """Markdown table of one mass (with the thesis' values below ours when given)."""
    n = table.shape[1]
    head = f"**F = {mass * G:.4g} N** (m = {mass} kg)\n\n| | " + " | ".join(
        str(i + 1) for i in range(n)) + " |\n|" + " --- |" * (n + 1) + "\n"
    rows = []
    for name, row in zip(("cf_x", "cf_y", "cf_z"), table, strict=True):
        rows.append(f"| {name} | " + " | ".join(f"{v:.4f}" for v in row) + " |")
        if reference is not None:
            k = ("cf_x", "cf_y", "cf_z").index(name)
            rows.append(f"| {name} thesis | " + " | ".join(f"{v:.4f}" for v in reference[k]) + " |")
    return head + "\n".join(rows) + "\n"
