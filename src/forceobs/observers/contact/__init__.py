"""Contact anywhere on the arm: detection (:mod:`.detect`) and isolation (:mod:`.isolate`)."""

from .detect import (
    Detection,
    Score,
    Thresholds,
    Uncertainty,
    calibrate,
    detect,
    noise_sigma,
    score,
    thresholds,
)
from .isolate import Isolation, isolate, link_names

__all__ = ["Detection", "Isolation", "Score", "Thresholds", "Uncertainty", "calibrate", "detect",
           "isolate", "link_names", "noise_sigma", "score", "thresholds"]
