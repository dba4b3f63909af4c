"""Colours of the browser view (one place, so the legend and the scene agree)."""

from __future__ import annotations

#: Tool trail while moving in free air (thesis fig. 3.2: green).
FREE = 0x2CA02C
#: Tool trail while in contact (thesis fig. 3.2: red).
CONTACT = 0xD62728
#: Ground-truth contact force (from the log).
TRUE_FORCE = 0x1F77B4
#: Estimated contact force (observer output).
ESTIMATE = 0xE040C0
#: Per-joint residual arrows.
RESIDUAL = 0x9467BD
#: Table / contact surface.
TABLE = 0xC8B89A
#: Generic rig parts (links, legs, shells).
PART = 0x8C8C8C
#: Contact states of the rig scenes, by name.
STATES = {
    "free": FREE,
    "contact": CONTACT,
    "one_point": 0xFFBF00,
    "two_point": CONTACT,
    "jammed": 0x7F0000,
    "inserted": 0x1F77B4,
    "unknown": 0x7F7F7F,
}


def css(color: int) -> str:
    """``#rrggbb`` of a 24-bit colour."""
    return f"#{int(color) & 0xFFFFFF:06x}"


def rgb01(color: int) -> tuple[float, float, float]:
    """Red, green, blue in [0, 1] of a 24-bit colour."""
    c = int(color)
    return ((c >> 16 & 255) / 255.0, (c >> 8 & 255) / 255.0, (c & 255) / 255.0)
