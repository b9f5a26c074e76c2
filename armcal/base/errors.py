"""The project's exception tree: one root, a few kinds, each also its matching builtin.

    ArmcalError
     +-- ConfigError (ValueError)        bad option, profile, bounds, settings
     +-- DataFileError (ValueError)      a pose, parameter or profile file is malformed
     +-- OutputError (OSError)           an output path is refused or cannot be written
          +-- SecondaryOutputError       the parameter file is written, a report or record not
     +-- IdentificationError             the data cannot support an identification
     +-- DriverError                     encoder I/O (see armcal.drivers.errors for the subtree)
          +-- NoHardwareError            no good sample from the encoders in the allowed time
     +-- Cancelled                       the caller cancelled a job: no result

Callers catch ``ArmcalError`` for "anything armcal refused or failed at"; the command line
turns it into a one-line message and a non-zero exit.
"""

from __future__ import annotations

from pathlib import Path


class ArmcalError(Exception):
    """Root of every error armcal raises on purpose."""


class ConfigError(ArmcalError, ValueError):
    """A setting, option or profile value is invalid."""


class DataFileError(ArmcalError, ValueError):
    """A file is malformed; the message names the file, and the line and column when known."""

    def __init__(
        self, path: str | Path, message: str, *, line: int | None = None, column: str | None = None
    ) -> None:
        self.path = str(path)
        self.line = line
        self.column = column
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column {column!r}"
        super().__init__(f"{where}: {message}")


class OutputError(ArmcalError, OSError):
    """An output is refused (not a regular file, in use, also an input) or cannot be written."""


class SecondaryOutputError(OutputError):
    """The primary output (the parameter file) is written, a secondary one (the report, the
    record) failed after it: the command exits 4 and says which is which."""


class IdentificationError(ArmcalError):
    """The data cannot support the requested identification; the message says what to collect."""


class DriverError(ArmcalError):
    """Encoder I/O failed; subclasses in ``armcal.drivers.errors`` say how."""

    #: What kind of incident this is, as counted and shown ("silent", "alarm", ...).
    kind = "driver"
    #: True when retrying cannot clear it: the source must be closed and reopened.
    permanent = False


class NoHardwareError(DriverError):
    """No good sample came from the encoders in the allowed time: the command exits 3."""

    kind = "no_hardware"
    permanent = True


class Cancelled(ArmcalError):
    """The caller cancelled the job (an API call's ``cancel`` event): there is no result."""
