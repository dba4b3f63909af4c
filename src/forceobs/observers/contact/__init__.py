"""Contact anywhere on the arm: detection (:mod:`.detect`), isolation (:mod:`.isolate`), and
both streaming (:mod:`.online`)."""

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
from .online import ContactDetector, ContactStatus

__all__ = [
    "ContactDetector",
    "ContactStatus",
    "Detection",
    "Isolation",
    "Score",
    "Thresholds",
    "Uncertainty",
    "calibrate",
    "detect",
    "isolate",
    "link_names",
    "noise_sigma",
    "score",
    "thresholds",
]
