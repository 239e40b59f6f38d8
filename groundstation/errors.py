"""The ground station's exceptions: one root, a kind for bad command-line input."""

from __future__ import annotations


class GroundStationError(Exception):
    """Root of every error the ground station raises on purpose."""


class OptionError(GroundStationError, ValueError):
    """A command-line option is malformed or out of range; ``field`` names it (e.g. ``--set``)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message
