"""pyserial URL handler ``armsim://NAME``: a simulated Modbus encoder line as a serial port.

The serial driver opens it with ``serial_for_url`` like any port. ``NAME`` is a line registered
with :func:`armcal.sim_fixtures.modbus_encoders.register_line`. Call :func:`install` once so
pyserial looks here for the ``armsim`` scheme; :func:`uninstall` undoes it. While the line's
``port_lost`` is set, opening, reading and writing fail as an unplugged adapter would.
"""

from __future__ import annotations

import threading
import time
import urllib.parse

import serial
from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from armcal.sim_fixtures.modbus_encoders import RequestFramer, SimModbusLine, lookup_line

PACKAGE = "sim_fixtures"


def install() -> None:
    if PACKAGE not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(PACKAGE)


def uninstall() -> None:
    if PACKAGE in serial.protocol_handler_packages:
        serial.protocol_handler_packages.remove(PACKAGE)


class Serial(SerialBase):
    """A serial port whose other end is a :class:`SimModbusLine`."""

    def open(self) -> None:
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:  # type: ignore[has-type]  # pyserial's SerialBase is untyped
            raise SerialException("Port is already open.")
        self._line = self._from_url(self._port)
        if self._line.port_lost:
            raise SerialException(f"could not open port {self._port}: device unplugged")
        self._framer = RequestFramer(self._line)
        self._rx = bytearray()
        self._rx_ready_s = 0.0
        self._cond = threading.Condition()
        self.is_open = True
        self._reconfigure_port()

    def close(self) -> None:
        self.is_open = False

    def _from_url(self, url: str) -> SimModbusLine:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "armsim":
            raise SerialException(f"expected a URL armsim://NAME, got {url!r}")
        if parts.query:
            raise SerialException(f"armsim:// takes no options, got {parts.query!r}")
        try:
            return lookup_line(parts.netloc)
        except KeyError as err:
            raise SerialException(str(err)) from None

    def _reconfigure_port(self) -> None:
        """Settings are ignored but still validated, as a real port would."""
        if not isinstance(self._baudrate, int) or not 0 < self._baudrate < 2**32:
            raise ValueError(f"invalid baudrate: {self._baudrate!r}")

    def _check(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        if self._line.port_lost:
            raise SerialException("device reports readiness to read but returned no data")

    @property
    def in_waiting(self) -> int:
        self._check()
        return len(self._rx) if time.monotonic() >= self._rx_ready_s else 0

    def write(self, data: bytes) -> int:
        self._check()
        for request, answer in self._framer.feed(bytes(data)):
            with self._cond:
                self._rx_ready_s = time.monotonic() + self._line.line_time_s(request, answer)
                self._rx += answer
                self._cond.notify_all()
        return len(data)

    def read(self, size: int = 1) -> bytes:
        self._check()
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        with self._cond:
            while len(self._rx) < size:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                self._cond.wait(left)
                self._check()
        wait_s = self._rx_ready_s - time.monotonic()
        if wait_s > 0:
            time.sleep(wait_s)
        out, self._rx = bytes(self._rx[:size]), self._rx[size:]
        return out

    def reset_input_buffer(self) -> None:
        self._check()
        with self._cond:
            self._rx.clear()

    def reset_output_buffer(self) -> None:
        self._check()

    def flush(self) -> None:
        self._check()
