"""Contact anywhere on the arm: detection (:mod:`.detect`), isolation (:mod:`.isolate`), and
both streaming (:mod:`.online`); the contact point on the surface and its force
(:mod:`.localize`, candidate points from :mod:`.surface`, the point-contact core both searches
share from :mod:`.core`, their options in :mod:`.settings`); two simultaneous contacts
(:mod:`.multi`)."""

from forceobs.observers.contact.core import ContactSurface, Kinematics
from forceobs.observers.contact.detect import (
    Detection,
    Score,
    Thresholds,
    Uncertainty,
    calibrate,
    detect_in_residual,
    noise_sigma,
    score,
    thresholds,
)
from forceobs.observers.contact.isolate import (
    ContactRun,
    Isolation,
    detect_contact,
    isolate,
    link_names,
)
from forceobs.observers.contact.localize import (
    ContactEstimate,
    ContactLocalizer,
    FilterPass,
    Localization,
    cone_lsq,
    filter_log,
    finish_localization,
    localize_contact,
    settle_events,
)
from forceobs.observers.contact.multi import TwoContactLocalization, localize_two_contacts
from forceobs.observers.contact.online import ContactDetector, ContactStatus
from forceobs.observers.contact.settings import LocalizerSettings, TwoContactSettings
from forceobs.observers.contact.surface import Surface, surface_from_robot

__all__ = [
    "ContactDetector",
    "ContactEstimate",
    "ContactLocalizer",
    "ContactRun",
    "ContactStatus",
    "ContactSurface",
    "Detection",
    "FilterPass",
    "Isolation",
    "Kinematics",
    "Localization",
    "LocalizerSettings",
    "Score",
    "Surface",
    "Thresholds",
    "TwoContactLocalization",
    "TwoContactSettings",
    "Uncertainty",
    "calibrate",
    "cone_lsq",
    "detect_contact",
    "detect_in_residual",
    "filter_log",
    "finish_localization",
    "isolate",
    "link_names",
    "localize_contact",
    "localize_two_contacts",
    "noise_sigma",
    "score",
    "settle_events",
    "surface_from_robot",
    "thresholds",
]
