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
from .isolate import ContactRun, Isolation, detect_log, isolate, link_names
from .online import ContactDetector, ContactStatus

__all__ = [
    "ContactDetector",
    "ContactRun",
    "ContactStatus",
    "Detection",
    "Isolation",
    "Score",
    "Thresholds",
    "Uncertainty",
    "calibrate",
    "detect",
    "detect_log",
    "isolate",
    "link_names",
    "noise_sigma",
    "score",
    "thresholds",
]
