"""Measurement noise and quantisation on logged joint signals (seeded; off by default).

The noise is added to the *logged* ``q, v, tau`` after the run (what an observer reads); the
simulated controller sees the true state. Order: Gaussian noise, then quantisation to a step
(an encoder count, a current-sensor LSB). Ground truth (``tau_ext``, ``wrench``) is untouched.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from forceobs.errors import InvalidParameter


@dataclass
class Noise:
    """Noise levels (standard deviations) and quantisation steps; 0 disables a term.

    Attributes:
        q_std: Position noise in rad.
        v_std: Velocity noise in rad/s.
        tau_std: Torque noise in N m.
        q_step: Position quantisation step in rad (e.g. 2 pi / 2**17 for a 17-bit encoder).
        v_step: Velocity quantisation step in rad/s.
        tau_step: Torque quantisation step in N m.
    """

    q_std: float = 0.0
    v_std: float = 0.0
    tau_std: float = 0.0
    q_step: float = 0.0
    v_step: float = 0.0
    tau_step: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            val = float(getattr(self, f.name))
            if not (val >= 0 and np.isfinite(val)):
                raise InvalidParameter(f.name, getattr(self, f.name), "must be a finite value >= 0")
            setattr(self, f.name, val)

    def to_dict(self) -> dict[str, float]:
        """JSON-ready settings."""
        return asdict(self)

    def apply(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Noisy, quantised copies of ``q, v, tau`` (shapes kept)."""
        out = []
        for x, std, step in ((q, self.q_std, self.q_step), (v, self.v_std, self.v_step),
                             (tau, self.tau_std, self.tau_step)):
            y = np.array(x, float, copy=True)
            if std > 0:
                y += rng.normal(0.0, std, size=y.shape)
            if step > 0:
                y = np.round(y / step) * step
            out.append(y)
        return out[0], out[1], out[2]


#: Named noise levels for the CLI (``--noise encoder``).
NOISE_PRESETS: dict[str, Noise] = {
    # 17-bit encoder, velocity from it with a little noise, torque from motor current
    "encoder": Noise(q_step=2 * np.pi / 2 ** 17, v_std=1e-3, tau_std=0.01, tau_step=1e-3),
    "none": Noise(),
}


def parse_noise(spec: Any) -> Noise | None:
    """A :class:`Noise` from ``None``, a Noise, a dict, a preset name or ``"q_std=1e-4,..."``.

    Raises:
        InvalidParameter: Unknown key or preset; the message lists the valid ones.
    """
    if spec is None or isinstance(spec, Noise):
        return spec
    if isinstance(spec, dict):
        names = {f.name for f in fields(Noise)}
        bad = sorted(set(spec) - names)
        if bad:
            raise InvalidParameter("noise", spec, f"unknown keys {bad}; use {sorted(names)}")
        return Noise(**spec)
    text = str(spec).strip()
    if text in NOISE_PRESETS:
        return NOISE_PRESETS[text]
    items: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, val = part.partition("=")
        try:
            if not sep:
                raise ValueError
            items[key.strip()] = float(val)
        except ValueError:
            raise InvalidParameter("noise", text, "use a preset (" + ", ".join(NOISE_PRESETS)
                                   + ") or KEY=VALUE pairs like q_std=1e-4,tau_std=0.01") from None
    return parse_noise(items)
