"""Contact anywhere on the arm: detection (:mod:`.detect`) and isolation (:mod:`.isolate`)."""

from .detect import Detection, Thresholds, Uncertainty, detect, noise_sigma, thresholds
from .isolate import Isolation, isolate, link_names

__all__ = ["Detection", "Isolation", "Thresholds", "Uncertainty", "detect", "isolate",
           "link_names", "noise_sigma", "thresholds"]
