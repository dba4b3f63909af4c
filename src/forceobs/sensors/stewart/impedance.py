"""Mechanical impedance of a position-controlled pneumatic leg (paper 003, eq. 4, 6, 17).

:class:`LegImpedance` (eq. 17, ``K (1 + T1 s) / s``) and :class:`RationalImpedance` turn the leg
error ``e = L - alpha Lr`` (m) into the load along the leg (N, positive pulling it out; the
paper's ``F_e`` is ``-f``); :func:`target_response` is ``alpha Lr`` (eq. 4) for a hold;
:func:`identify_impedance` fits them to a force/displacement record (fig. 7) made by
:func:`impedance_experiment`. Discretisations and fits: docs/stewart.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from forceobs.errors import InvalidParameter
from forceobs.sensors.stewart.pneumatic import LegParameters, simulate_legs

K_PAPER = 6.0e4
T1_PAPER = 0.13


@dataclass(frozen=True)
class LegImpedance:
    """``I_mp = K (1 + T1 s) / s`` (eq. (17)).

    Attributes:
        K: Integral stiffness, N/m (paper: 6.0e4).
        T1: Time constant, s (paper: 0.13); ``K T1`` is the stiffness at high frequency, N/m.
    """

    K: float = K_PAPER
    T1: float = T1_PAPER

    def __post_init__(self) -> None:
        for name in ("K", "T1"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidParameter(name, v, "must be a positive number (K in N/m, T1 in s)")

    def response(self, freq: np.ndarray) -> np.ndarray:
        """Complex impedance at frequencies ``freq`` (Hz), N/m."""
        s = 2j * np.pi * np.asarray(freq, float)
        return self.K * (1 + self.T1 * s) / s

    def force(self, error: np.ndarray, dt: float) -> np.ndarray:
        """Leg forces (N) from displacement errors ``e = L - alpha Lr`` (m), eq. (6) and (17).

        Args:
            error: Errors, shape (N,) or (N, n); the integral starts at zero at the first sample.
            dt: Sampling period, s.
        """
        e = np.asarray(error, float)
        if not dt > 0:
            raise InvalidParameter("dt", dt, "must be a positive sampling period in s")
        integral = np.zeros_like(e)
        integral[1:] = np.cumsum(0.5 * (e[1:] + e[:-1]), axis=0) * dt
        return self.K * (self.T1 * e + integral)


@dataclass(frozen=True)
class RationalImpedance:
    """``I_mp = (c2 s^2 + c1 s + c0) / (s (1 + a1 s))``: eq. (17) with one more zero and pole.

    The shape of the full eq. (7) in the band of a human push (a double zero near ``omega_n``, a
    pole near ``2 omega_n``), which eq. (17) approximates with a single zero.

    Attributes:
        c2: N s/m. c1: N/m. c0: N/(m s) (``K`` of the integral term). a1: s.
    """

    c2: float
    c1: float
    c0: float
    a1: float

    def __post_init__(self) -> None:
        v = (self.c2, self.c1, self.c0, self.a1)
        if not (all(np.isfinite(v)) and self.c0 > 0 and self.a1 > 0):
            raise InvalidParameter("impedance", v, "needs c0 > 0 and a1 > 0 (a stable leg model)")

    @property
    def K(self) -> float:
        """Integral stiffness (low-frequency ``K / s``), N/m."""
        return self.c0

    @property
    def T1(self) -> float:
        """Time constant of the equivalent eq. (17) at low frequency, s."""
        return (self.c1 - self.a1 * self.c0) / self.c0

    def response(self, freq: np.ndarray) -> np.ndarray:
        """Complex impedance at frequencies ``freq`` (Hz), N/m."""
        s = 2j * np.pi * np.asarray(freq, float)
        return (self.c2 * s ** 2 + self.c1 * s + self.c0) / (s * (1 + self.a1 * s))

    def force(self, error: np.ndarray, dt: float) -> np.ndarray:
        """Leg forces (N) from displacement errors (m), Tustin-discretised; see
        :meth:`LegImpedance.force`."""
        return signal.lfilter(*self.filter(dt), np.asarray(error, float), axis=0)

    def filter(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Tustin coefficients ``(b, a)`` of the impedance at sampling period ``dt`` (s)."""
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidParameter("dt", dt, "must be a positive sampling period in s")
        num, den, _ = signal.cont2discrete(([self.c2, self.c1, self.c0], [self.a1, 1.0, 0.0]), dt,
                                           method="bilinear")
        return np.ravel(num), np.ravel(den)


#: How the position controller applies the reference between samples (:func:`target_response`).
HOLDS = ("zoh", "linear", "tustin")


def target_response(l_ref: np.ndarray, dt: float, omega_n: float = 8.0, zeta: float = 1.0,
                    hold: str = "zoh") -> np.ndarray:
    """``alpha Lr``: the references (m, deviations from a start at rest) through eq. (4).

    ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` sampled at ``dt`` s; ``hold``: ``zoh`` (default, exact for
    a digital position controller), ``linear`` or ``tustin`` (lags a held reference by half a
    sample: a ghost force of about ``K dt / 2`` per metre of reference travel).
    """
    r = np.asarray(l_ref, float)
    r0 = r[:1]
    return signal.lfilter(*target_filter(dt, omega_n, zeta, hold), r - r0, axis=0) + r0


def target_filter(dt: float, omega_n: float = 8.0, zeta: float = 1.0, hold: str = "zoh"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Discrete ``(b, a)`` of eq. (4) for :func:`target_response` (same arguments)."""
    if hold not in HOLDS:
        raise InvalidParameter("hold", hold, f"use one of {', '.join(HOLDS)}")
    if not (np.isfinite(dt) and dt > 0):
        raise InvalidParameter("dt", dt, "must be a positive sampling period in s")
    for name, v in (("omega_n", omega_n), ("zeta", zeta)):
        if not (np.isfinite(v) and v > 0):
            raise InvalidParameter(name, v, "must be a positive finite number")
    method = {"zoh": "zoh", "linear": "foh", "tustin": "bilinear"}[hold]
    num, den, _ = signal.cont2discrete(([omega_n ** 2], [1.0, 2 * zeta * omega_n, omega_n ** 2]),
                                       dt, method=method)
    return np.ravel(num), np.ravel(den)


@dataclass(frozen=True)
class ImpedanceFit:
    """Result of :func:`identify_impedance`.

    Attributes:
        impedance: The fitted model.
        freq: Frequencies of the measured response, Hz.
        measured: Measured impedance ``F / L`` at ``freq``, N/m (complex).
        coherence: Magnitude-squared coherence of force and displacement at ``freq``.
        band: Frequency band (Hz) the fit used.
        rel_error: Median relative error ``|model / measured - 1|`` inside the band.
    """

    impedance: LegImpedance | RationalImpedance
    freq: np.ndarray
    measured: np.ndarray
    coherence: np.ndarray
    band: tuple[float, float]
    rel_error: float


def identify_impedance(force: np.ndarray, displacement: np.ndarray, dt: float, *,
                       band: tuple[float, float] | None = None, nperseg: int = 32768,
                       order: int = 1) -> ImpedanceFit:
    """Fit an impedance model to a force/displacement record (fig. 7; docs/stewart.md).

    ``S_ff / S_fl`` (Welch, ``nperseg``) fitted in ``band`` on the relative error, bins weighted
    ``1 / f``: ``order=1`` ``K`` and ``T1`` of eq. (17); ``order=2`` a :class:`RationalImpedance`.

    Args:
        force: Applied load along the leg, N (positive pulling out), (N,).
        displacement: Piston displacement deviation, m, (N,); ``dt``: sampling period, s.
        band: Frequencies (Hz) to fit (default 0.04-0.4 for order 1, 0.04-2 for order 2).

    Raises:
        InvalidParameter: Too short a record for the band, or a fit that is not physical.
    """
    if order not in (1, 2):
        raise InvalidParameter("order", order, "use 1 (eq. 17) or 2 (RationalImpedance)")
    if band is None:
        band = (0.04, 0.4) if order == 1 else (0.04, 2.0)
    f = np.asarray(force, float).ravel()
    x = np.asarray(displacement, float).ravel()
    if f.shape != x.shape:
        raise InvalidParameter("displacement", x.shape, f"must match force {f.shape}")
    nperseg = min(nperseg, len(f))
    if nperseg * dt * band[0] < 1.0:
        raise InvalidParameter("band", band, f"the lowest frequency needs segments of at least "
                                             f"{1 / (band[0] * dt):.0f} samples; record longer")
    fq, s_ff = signal.welch(f, fs=1 / dt, nperseg=nperseg)
    _, s_fx = signal.csd(f, x, fs=1 / dt, nperseg=nperseg)
    _, coh = signal.coherence(f, x, fs=1 / dt, nperseg=nperseg)
    keep = fq > 0
    fq, meas, coh = fq[keep], s_ff[keep] / s_fx[keep], coh[keep]
    sel = (fq >= band[0]) & (fq <= band[1])
    if sel.sum() < 3:
        raise InvalidParameter("band", band, "contains fewer than 3 FFT bins; widen it")
    w, m = 2 * np.pi * fq[sel], meas[sel]
    wt = 1 / np.sqrt(w)  # equal weight per octave on linearly spaced FFT bins
    if order == 2:
        model2 = _fit_rational(w, m, wt)
        err = float(np.median(np.abs(model2.response(fq[sel]) / m - 1)))
        return ImpedanceFit(model2, fq, meas, coh, (float(band[0]), float(band[1])), err)
    A = np.column_stack([1 / (1j * w) / m, 1 / m]) * wt[:, None]
    rows = np.vstack([A.real, A.imag])
    rhs = np.concatenate([wt, np.zeros(len(w))])
    k, c = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    if not (k > 0 and c > 0):
        raise InvalidParameter("force", "record", f"fit gave K={k:.3g}, K*T1={c:.3g}: not a "
                                                  "K(1+T1 s)/s leg; check the signals and band")
    model = LegImpedance(float(k), float(c / k))
    err = float(np.median(np.abs(model.response(fq[sel]) / m - 1)))
    return ImpedanceFit(model, fq, meas, coh, (float(band[0]), float(band[1])), err)


def _fit_rational(w: np.ndarray, m: np.ndarray, wt: np.ndarray) -> RationalImpedance:
    """Levy / Sanathanan-Koerner fit of ``(c2 s^2 + c1 s + c0) / (s (1 + a1 s))`` to ``m``."""
    s = 1j * w
    a1 = 0.0
    for _ in range(8):
        # c0 + c1 s + c2 s^2 - a1 s^2 m = s m, each row scaled to a relative error
        scale = wt / np.abs(s * m * (1 + a1 * s))
        A = np.column_stack([np.ones_like(s), s, s ** 2, -s ** 2 * m]) * scale[:, None]
        rhs = s * m * scale
        sol = np.linalg.lstsq(np.vstack([A.real, A.imag]), np.concatenate([rhs.real, rhs.imag]),
                              rcond=None)[0]
        c0, c1, c2, a1 = (float(v) for v in sol)
    try:
        return RationalImpedance(c2, c1, c0, a1)
    except InvalidParameter:
        raise InvalidParameter("force", "record", f"order-2 fit gave c0={c0:.3g}, a1={a1:.3g}: "
                                                  "not a stable leg; use order=1 or another band"
                               ) from None


def impedance_experiment(params: LegParameters | None = None, *, duration: float = 330.0,
                         force_rms: float = 10.0, cutoff: float = 3.0, seed: int = 0
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random force on one simulated leg held in position (fig. 7): ``(t, force, displacement)``.

    Units s, N, m, (N,) each; ``force_rms`` N, ``cutoff`` Hz of the 2nd-order shaping low-pass.
    """
    p = params or LegParameters()
    n = int(round(duration / p.dt))
    rng = np.random.default_rng(seed)
    b, a = signal.butter(2, cutoff * 2 * p.dt)
    f = signal.lfilter(b, a, rng.standard_normal(n))
    f *= force_rms / np.std(f)
    x, _ = simulate_legs(np.zeros((n, 1)), f[:, None], p)
    return np.arange(n) * p.dt, f, x[:, 0]
