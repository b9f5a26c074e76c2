"""Modbus RTU encoders on one RS-485 line, read with function 0x03 through pyserial.

One sample polls the six addresses in turn, keeping the Modbus serial line's silent interval
(t3.5) before every request, and records when the poll started and ended. The port is opened
with ``serial_for_url``, so a device path, a pty or any pyserial URL (``loop://``,
``rfc2217://``, ``armsim://``) works. A port that fails (a USB adapter pulled) is one "bus lost"
incident: it is closed and reopened by later reads with a backoff, and the incident ends ("bus
back") with the next sample.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import Any

import serial

from armcal.base.errors import ConfigError
from armcal.drivers import modbus_codec as mb
from armcal.drivers.base import LOST_PREFIX, Backoff, EncoderSource, EncoderStatus, Sample
from armcal.drivers.config import RESPONSE_TIMEOUT_S, joint_ids, joint_scaling, positive
from armcal.drivers.errors import (
    DriverInitError,
    EncoderFaultError,
    EncoderTimeoutError,
    FrameError,
    PortLostError,
)

log = logging.getLogger(__name__)

try:
    import termios

    #: What opening a port raises: pyserial's own error, OS errors, and termios's refusals
    #: (a pty refuses parity, for example) which are not OSError.
    _OPEN_ERRORS: tuple[type[Exception], ...] = (
        serial.SerialException,
        OSError,
        ValueError,
        termios.error,
    )
    #: What a port that went away raises mid-transaction: flush (tcdrain) and reset (tcflush)
    #: of a pty whose other end closed fail with termios.error (EIO), which is not OSError.
    _LOST_ERRORS: tuple[type[Exception], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # Windows
    _OPEN_ERRORS = (serial.SerialException, OSError, ValueError)
    _LOST_ERRORS = (serial.SerialException, OSError)


class ModbusEncoderSource(EncoderSource):
    """Six Modbus RTU encoders on one line.

    :param port: device path, pty path or pyserial URL.
    :param baudrate, parity, stopbits: line settings (Modbus default 8E1).
    :param addresses: Modbus address of joints 1..6.
    :param counts_per_rev: one or six resolutions (counts per revolution).
    :param direction: +1 or -1 per joint; :param offset_deg: degrees added after direction.
    :param register: first holding register of the position (0-based protocol address).
    :param width_bits: 16 (one register) or 32 (two registers).
    :param word_order: "big" (high word first) or "little", for 32-bit positions.
    :param status_offset: register offset (from ``register``) of a status word read in the
        same request, or None.
    :param alarm_mask: status bits that mean the position is invalid (an alarm).
    :param warning_mask: status bits that flag a warning on a valid position.
    :param response_timeout_s: wait for an encoder's answer before calling it silent.
    :param reconnect_interval_s: least time between attempts to reopen a lost port (doubling
        up to 2 s while it stays away).
    :param serial_options: further ``serial_for_url`` arguments, passed through.
    """

    def __init__(
        self,
        *,
        port: str,
        baudrate: int = 115200,
        parity: str = "E",
        stopbits: int = 1,
        addresses: Sequence[int] = (1, 2, 3, 4, 5, 6),
        counts_per_rev: int | Sequence[int],
        direction: int | Sequence[int] = 1,
        offset_deg: float | Sequence[float] = 0.0,
        register: int = 0,
        width_bits: int = 32,
        word_order: str = "big",
        status_offset: int | None = None,
        alarm_mask: int = 0xFFFF,
        warning_mask: int = 0,
        response_timeout_s: float = RESPONSE_TIMEOUT_S,
        reconnect_interval_s: float = 0.5,
        **serial_options: Any,
    ) -> None:
        super().__init__(joint_scaling(counts_per_rev, direction, offset_deg))
        if width_bits not in (16, 32):
            raise ConfigError(f"width_bits must be 16 or 32, got {width_bits}")
        if word_order not in mb.WORD_ORDERS:
            raise ConfigError(f"word_order must be one of {mb.WORD_ORDERS}")
        if parity not in ("N", "E", "O") or stopbits not in (1, 2):
            raise ConfigError(f"parity N/E/O and stopbits 1/2, got {parity!r} {stopbits!r}")
        self.port = port
        self.baudrate = int(positive("baudrate", baudrate))
        self.parity = parity
        self.stopbits = stopbits
        self.addresses = joint_ids("addresses", addresses, 1, 247)
        self.register = register
        self.width_bits = width_bits
        self.word_order = word_order
        self.status_offset = status_offset
        self.alarm_mask = alarm_mask
        self.warning_mask = warning_mask
        self.response_timeout_s = positive("response_timeout_s", response_timeout_s)
        self.reconnect_interval_s = reconnect_interval_s
        self.serial_options = serial_options
        words = width_bits // 16
        self.count = max(words, (status_offset + 1) if status_offset is not None else 0)
        #: t3.5 of this line (s): the silence before every request and after a bad frame.
        self.silent_interval_s = mb.silent_interval_s(self.baudrate, mb.char_bits(parity, stopbits))
        self._serial: serial.SerialBase | None = None
        self._last_activity_s = 0.0
        self._next_reconnect_s = 0.0
        self._backoff = Backoff(reconnect_interval_s)
        self._recovering = False

    # --- hooks ------------------------------------------------------------------------------

    def _open_internal(self) -> None:
        try:
            self._serial = self._connect()
        except PortLostError as err:
            raise DriverInitError(str(err)) from err.__cause__

    def _read_internal(self, timeout_s: float) -> Sample:
        if self._serial is None:
            self._reconnect(timeout_s)
        poll_start_s = time.time()
        counts, status = [], []
        for joint, address in enumerate(self.addresses, start=1):
            position, flags = self._poll(joint, address)
            counts.append(position)
            status.append(flags)
        poll_end_s = time.time()
        if self._recovering:
            status = [s | EncoderStatus.RECOVERED for s in status]
            self._recovering = False
            self._backoff.reset()
        return Sample(
            timestamp_s=(poll_start_s + poll_end_s) / 2,
            angles_deg=self.scaling.to_degrees(counts),
            counts=tuple(counts),
            status=tuple(status),
            poll_start_s=poll_start_s,
            poll_end_s=poll_end_s,
        )

    def _close_internal(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None

    # --- port -------------------------------------------------------------------------------

    def _connect(self) -> serial.SerialBase:
        """The port, opened with nothing in its input: a round after a reopen holds only
        answers to requests sent after it (no answer from before is read as one of them)."""
        try:
            port = serial.serial_for_url(
                self.port,
                baudrate=self.baudrate,
                parity=self.parity,
                stopbits=self.stopbits,
                bytesize=8,
                timeout=self.response_timeout_s,
                **self.serial_options,
            )
            port.reset_input_buffer()
            return port
        except _OPEN_ERRORS as err:
            raise PortLostError(
                f"{LOST_PREFIX}cannot open serial port {self.port!r}: {err}; check the adapter's "
                "USB plug and cable"
            ) from err

    def _reconnect(self, timeout_s: float) -> None:
        """Reopen a lost port, at most every ``reconnect_interval_s``."""
        wait_s = self._next_reconnect_s - time.monotonic()
        if wait_s > 0:
            time.sleep(min(wait_s, timeout_s))
            if wait_s > timeout_s:
                raise PortLostError(f"{LOST_PREFIX}serial port {self.port!r}; reopening soon")
        self._next_reconnect_s = time.monotonic() + self._backoff.next_s()
        self._serial = self._connect()
        self._recovering = True
        log.info("serial port %s reopened", self.port)

    def _lost(self, err: Exception) -> PortLostError:
        if self._serial is not None:
            try:
                self._serial.close()
            except (serial.SerialException, OSError):
                log.debug("closing the lost port failed too", exc_info=True)
        self._serial = None
        self._next_reconnect_s = time.monotonic() + self._backoff.next_s()
        lost = PortLostError(
            f"{LOST_PREFIX}serial port {self.port!r} gone ({err}); check the adapter's USB plug "
            "and cable"
        )
        lost.__cause__ = err
        return lost

    # --- one transaction --------------------------------------------------------------------

    def probe(self, address: int) -> tuple[int, int | None]:
        """Ask any address for the configured registers (``armcal encoders --scan``): its
        position in counts and its status word (None without ``status_offset``), unjudged.

        :raises EncoderTimeoutError, FrameError, EncoderFaultError (an exception answer),
            PortLostError: as a read would.
        """
        self._check_open()
        if self._serial is None:
            self._reconnect(self.response_timeout_s)
        registers = self._registers(0, address)
        position = mb.registers_to_counts(registers, self.width_bits, self.word_order)
        return position, None if self.status_offset is None else registers[self.status_offset]

    def _poll(self, joint: int, address: int) -> tuple[int, EncoderStatus]:
        """One request/response with one encoder; position in counts and status flags."""
        registers = self._registers(joint, address)
        position = mb.registers_to_counts(registers, self.width_bits, self.word_order)
        flags = EncoderStatus.OK
        if self.status_offset is not None:
            word = registers[self.status_offset]
            if word & self.alarm_mask:
                raise EncoderFaultError(
                    f"joint {joint} (address {address}) reports alarm bits 0x{word:04X}",
                    joint=joint,
                    node=address,
                    error_code=word,
                )
            if word & self.warning_mask:
                flags |= EncoderStatus.WARNING
        return position, flags

    def _registers(self, joint: int, address: int) -> list[int]:
        """One request/response: the registers read, or the fault (joint 0: none named)."""
        who = f"joint {joint} (address {address})" if joint else f"address {address}"
        ids = {"joint": joint or None, "node": address}
        try:
            return self._transact(who, ids, address)
        except mb.CodecError as err:
            self._resync()
            raise FrameError(f"{who}: {err}", code=err.code, **ids) from err
        except EncoderTimeoutError:
            self._resync(late_answer=True)  # a late answer must not be read as the next encoder's
            raise
        except mb.ModbusException as err:
            raise EncoderFaultError(f"{who}: {err}", **ids, error_code=err.exception_code) from err
        except _LOST_ERRORS as err:
            raise self._lost(err) from err

    def _transact(self, who: str, ids: dict[str, Any], address: int) -> list[int]:
        assert self._serial is not None
        port = self._serial
        gap_s = self.silent_interval_s - (time.perf_counter() - self._last_activity_s)
        if gap_s > 0:
            time.sleep(gap_s)
        port.write(mb.read_request(address, self.register, self.count))
        port.flush()
        head = port.read(2)
        self._last_activity_s = time.perf_counter()
        if not head:
            raise EncoderTimeoutError(
                f"{who} did not answer within {self.response_timeout_s} s", **ids
            )
        if len(head) == 2 and head[1] & mb.EXCEPTION_FLAG:
            rest = mb.EXCEPTION_LENGTH - 2
        else:
            rest = mb.response_length(self.count) - len(head)
        frame = head + port.read(rest)
        self._last_activity_s = time.perf_counter()
        return mb.decode_response(frame, address, self.count)

    def _resync(self, *, late_answer: bool = False) -> None:
        """After a bad frame: wait out the line's silence, then drop whatever is left.

        After a timeout the answer may still be on its way: wait one more response time for it
        (a read of one whole frame returns as soon as it is in), so that it is dropped here and
        not read as the next encoder's, which would blame a second, healthy encoder.
        """
        assert self._serial is not None
        try:
            if late_answer:
                self._serial.read(mb.response_length(self.count))
            time.sleep(max(self.silent_interval_s, 0.002))
            self._serial.reset_input_buffer()
        except _LOST_ERRORS as err:
            raise self._lost(err) from err
