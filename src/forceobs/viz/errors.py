"""Errors of the browser view."""

from __future__ import annotations

from forceobs.errors import ForceobsError


class ViewerError(ForceobsError):
    """The Meshcat server cannot be started or reached, or a scene input cannot be shown."""


class PortInUse(ViewerError):
    """A port on 127.0.0.1 is taken by another program.

    Attributes:
        port: The port that was asked for.
    """

    def __init__(self, port: int, what: str = "web") -> None:
        self.port = port
        super().__init__(
            f"port={port}: the {what} port on 127.0.0.1 is in use by another program; pass another "
            f"--port, or leave it out to take the next free one")
