"""Encoder I/O errors: a shallow subtree of :class:`armcal.base.errors.DriverError`.

    DriverError
     +-- DriverInitError                 the bus or port cannot be opened, or an encoder
     |                                   disagrees with the configuration at connect
     +-- DriverStateError                an I/O method was called on a closed source
     +-- EncoderTimeoutError (TimeoutError)  an encoder did not answer in time
     +-- FrameError                      a frame failed a check: ``code`` is "crc", "late",
     |                                   "garbage", "truncated", "length" or "exception"
     +-- EncoderFaultError               the encoder itself reports an alarm (EMCY, alarm bits)
     +-- BusError                        CAN error frame, error-passive, send failure
     +-- LinkLostError (ConnectionError) the bus itself went: CAN interface gone or down,
     |    |                              bus-off; the source reopens it by itself
     |    +-- PortLostError              the serial port disappeared or failed

     +-- HostTimingError                 the host, not an encoder, was late: answers to a SYNC
                                         all came after the next one, or SYNCs went unseen

Every fault is also recorded as a :class:`armcal.drivers.base.FaultEvent` on the source that saw it,
so the caller can count and report faults that a later retry hid. Each class's ``kind`` is the
incident kind counted and shown; ``permanent`` (set on an instance) says that retrying cannot
clear the fault and the source must be closed and reopened.
"""

from __future__ import annotations

from armcal.base.errors import DriverError


class DriverInitError(DriverError):
    """Opening the bus or port failed, or an encoder's identity or resolution is wrong."""

    kind = "open"


class DriverStateError(DriverError):
    """An I/O method was called on a source that is not open."""

    kind = "closed"

    def __init__(self, message: str = "Attempting to use an encoder source that is not open"):
        super().__init__(message)


class _JointError(DriverError):
    """A fault tied to one encoder: ``joint`` (1-based) and its node ID or Modbus address."""

    def __init__(self, message: str, *, joint: int | None = None, node: int | None = None):
        self.joint = joint
        self.node = node
        super().__init__(message)


class EncoderTimeoutError(_JointError, TimeoutError):
    """An encoder did not answer in time; the message names the joint(s) and node/address."""

    kind = "silent"


class FrameError(_JointError):
    """A frame was garbage, truncated, of the wrong length or failed its CRC (see ``code``)."""

    CODES = ("crc", "garbage", "truncated", "length", "exception", "late")

    def __init__(
        self, message: str, *, code: str, joint: int | None = None, node: int | None = None
    ):
        if code not in self.CODES:
            raise ValueError(f"unknown frame error code {code!r}")
        self.code = code
        self.kind = code if code in ("crc", "late") else "frame"
        super().__init__(f"{message} [{code}]", joint=joint, node=node)


class EncoderFaultError(_JointError):
    """The encoder reports an alarm or error bits; its position is not trusted until it clears."""

    kind = "alarm"

    def __init__(
        self,
        message: str,
        *,
        joint: int | None = None,
        node: int | None = None,
        error_code: int | None = None,
    ):
        self.error_code = error_code
        super().__init__(message, joint=joint, node=node)


class BusError(DriverError):
    """The CAN bus reported an error frame or error-passive, or a send failed."""

    kind = "bus"


class LinkLostError(DriverError, ConnectionError):
    """The bus itself went (a CAN interface deleted or down, bus-off, a serial port gone): one
    "bus lost" incident, which the source clears itself by reopening the bus with a backoff.
    Readers must not close and reopen such a source (the acquisition's ``GiveUpRule`` does not).
    """

    kind = "lost"


class PortLostError(LinkLostError):
    """The serial port disappeared or stopped working; the next reads reopen it."""


class HostTimingError(DriverError):
    """The host was late, not an encoder: every answer to a SYNC came after the next SYNC (the
    SYNC went out late, or the process answering or reading was not scheduled), or our own SYNC
    echo went unseen. No joint is to blame."""

    kind = "host-timing"
