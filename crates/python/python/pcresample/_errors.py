"""The exceptions of pcresample. Every one is a ``pcresample.Error``; each also derives
from the built-in exception a Python caller would catch for it."""

from typing import Optional


class Error(Exception):
    """Any error of pcresample."""


class InputError(Error, ValueError):
    """Bad input data, such as a NaN or infinite coordinate: ``row`` is the first bad row
    (None where no single row is at fault)."""

    def __init__(self, message: str, row: Optional[int] = None):
        super().__init__(message)
        self.row = row


class ParameterError(Error, ValueError):
    """An option out of range or malformed (the message says which and why)."""


class FileError(Error, OSError):
    """A file that cannot be read or written as asked: ``path`` names it."""

    def __init__(self, message: str, path: Optional[str] = None):
        super().__init__(message)
        self.path = path

    def __str__(self) -> str:
        return str(self.args[0])


class DeviceError(Error, RuntimeError):
    """No GPU adapter, or the device refused the work (``device="cpu"`` avoids it)."""
