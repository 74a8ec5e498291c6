"""Exceptions raised by predgait.

Every error a user can trigger with bad input derives from :class:`PredgaitError` and names
the file and the field (or element) at fault, so the CLI can print it without a traceback.
"""
from __future__ import annotations


class PredgaitError(Exception):
    """Base class of all predgait errors meant for the user."""


class ModelError(PredgaitError):
    """A model file (.osim) that cannot be read or holds an element predgait cannot represent."""

    def __init__(self, file, message: str, element: str | None = None, name: str | None = None):
        self.file = str(file)
        self.element = element
        self.name = name
        where = ""
        if element:
            where = f" {element}"
            if name:
                where += f" '{name}'"
            where += ":"
        super().__init__(f"{self.file}:{where} {message}")


class DataError(PredgaitError):
    """A data file that is missing, malformed, in the wrong units or holds NaNs."""

    def __init__(self, file, message: str, field: str | None = None):
        self.file = str(file)
        self.field = field
        where = f" [{field}]" if field else ""
        super().__init__(f"{self.file}{where}: {message}")


class ConfigError(PredgaitError):
    """A scenario configuration field that is missing, of the wrong type or out of range."""

    def __init__(self, field: str, message: str, file=None):
        self.field = field
        self.file = None if file is None else str(file)
        prefix = f"{self.file}: " if file is not None else ""
        super().__init__(f"{prefix}field '{field}': {message}")


class BridgeError(PredgaitError):
    """The OpenSim bridge subprocess failed or OpenSim is not installed."""


class SolverError(PredgaitError):
    """IPOPT did not converge; ``status`` holds IPOPT's return status."""

    def __init__(self, status: str, message: str = ""):
        self.status = status
        super().__init__(f"solver status {status}" + (f": {message}" if message else ""))
