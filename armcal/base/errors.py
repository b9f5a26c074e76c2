"""The project's exception tree: one root, a few kinds, each also its matching builtin.

    ArmcalError
     +-- ConfigError (ValueError)        bad option, profile, bounds, settings
     +-- DataFileError (ValueError)      a pose, parameter or profile file is malformed
     +-- OutputError (OSError)           an output path is refused or cannot be written
     |    +-- SecondaryOutputError       the primary output is written, a later one not: exit 4
     +-- IdentificationError             the data cannot support an identification
     +-- DriverError                     encoder I/O (see armcal.drivers.errors for the subtree)
     |    +-- NoAnswerError              the encoders never answered: exit status 3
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
    """The primary output (the parameter file; verify: the report) is written, a secondary one
    (the report link, the record) failed after it: the command exits 4 and says which is which
    (``docs/robustness.md``, "Order of a job's outputs")."""


class IdentificationError(ArmcalError):
    """The data cannot support the requested identification; the message says what to collect."""


class DriverError(ArmcalError):
    """Encoder I/O failed; subclasses in ``armcal.drivers.errors`` say how."""

    #: What kind of incident this is, as counted and shown ("silent", "alarm", ...).
    kind = "driver"
    #: True when retrying cannot clear it: the source must be closed and reopened.
    permanent = False


class NoAnswerError(DriverError):
    """The encoders never gave a good sample in the allowed time from the open: nothing is
    connected, powered or configured as the options say. The message names what did not
    answer and what to check. (An encoder falling silent after answering is an incident.)"""

    kind = "silent"
    permanent = True


class Cancelled(ArmcalError):
    """The caller cancelled the job (an API call's ``cancel`` event): there is no result."""
