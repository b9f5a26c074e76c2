"""Modbus RTU frames for function 0x03 (read holding registers), CRC-16/MODBUS and line timing.

Pure bytes, no pyserial: the driver and the simulated encoder line share it, and tests compare
it with the examples of the Modbus application protocol and serial line documents.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

READ_HOLDING_REGISTERS = 0x03
EXCEPTION_FLAG = 0x80
#: Registers one 0x03 request may ask for (Modbus application protocol 6.3).
MAX_REGISTERS = 125

EXCEPTION_CODES = {
    0x01: "illegal function",
    0x02: "illegal data address",
    0x03: "illegal data value",
    0x04: "server device failure",
    0x05: "acknowledge",
    0x06: "server device busy",
    0x08: "memory parity error",
    0x0A: "gateway path unavailable",
    0x0B: "gateway target device failed to respond",
}
WORD_ORDERS = ("big", "little")


class CodecError(ValueError):
    """A frame does not decode; ``code`` is "crc", "garbage", "truncated" or "length"."""

    def __init__(self, message: str, code: str):
        self.code = code
        super().__init__(message)


class ModbusException(Exception):
    """The server answered with an exception response (function | 0x80)."""

    def __init__(self, function: int, exception_code: int):
        self.function = function
        self.exception_code = exception_code
        text = EXCEPTION_CODES.get(exception_code, "unknown exception")
        super().__init__(
            f"Modbus exception 0x{exception_code:02X} ({text}) to function 0x{function:02X}"
        )


def crc16_modbus(data: bytes) -> int:
    """CRC-16/MODBUS (poly 0xA001 reflected, init 0xFFFF); sent low byte first."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def with_crc(body: bytes) -> bytes:
    return body + struct.pack("<H", crc16_modbus(body))


def crc_ok(frame: bytes) -> bool:
    return len(frame) >= 4 and crc16_modbus(frame[:-2]) == struct.unpack("<H", frame[-2:])[0]


def read_request(address: int, register: int, count: int) -> bytes:
    """``01 03 00 00 00 0A C5 CD``: address 1 reads 10 registers from register 0."""
    if not 1 <= count <= MAX_REGISTERS:
        raise ValueError(f"register count {count} outside 1..{MAX_REGISTERS}")
    return with_crc(struct.pack(">BBHH", address, READ_HOLDING_REGISTERS, register, count))


def decode_read_request(frame: bytes) -> tuple[int, int, int]:
    """(address, register, count) of an 8-byte 0x03 request."""
    if len(frame) != 8:
        raise CodecError(f"request needs 8 bytes, got {len(frame)}", "length")
    if not crc_ok(frame):
        raise CodecError("request CRC mismatch", "crc")
    address, function, register, count = struct.unpack(">BBHH", frame[:6])
    if function != READ_HOLDING_REGISTERS:
        raise CodecError(f"function 0x{function:02X} is not 0x03", "garbage")
    return address, register, count


def read_response(address: int, registers: Sequence[int]) -> bytes:
    values = struct.pack(f">{len(registers)}H", *registers)
    return with_crc(bytes((address, READ_HOLDING_REGISTERS, len(values))) + values)


def exception_response(address: int, function: int, exception_code: int) -> bytes:
    """``01 83 02 C0 F1``: address 1 refuses function 0x03 with illegal data address."""
    return with_crc(bytes((address, function | EXCEPTION_FLAG, exception_code)))


def response_length(count: int) -> int:
    """Bytes of a normal 0x03 response: address, function, byte count, data, CRC."""
    return 5 + 2 * count


#: Bytes of an exception response: address, function | 0x80, code, CRC.
EXCEPTION_LENGTH = 5


def decode_response(frame: bytes, address: int, count: int) -> list[int]:
    """The registers of a complete response frame from ``address``.

    :raises ModbusException: an exception response.
    :raises CodecError: wrong address or function ("garbage"), length, or CRC.
    """
    if len(frame) < EXCEPTION_LENGTH:
        raise CodecError(f"{len(frame)} bytes is too short for a response", "truncated")
    if frame[0] != address:
        raise CodecError(f"answer from address {frame[0]}, expected {address}", "garbage")
    if frame[1] == READ_HOLDING_REGISTERS | EXCEPTION_FLAG:
        if not crc_ok(frame[:EXCEPTION_LENGTH]):
            raise CodecError("exception response CRC mismatch", "crc")
        raise ModbusException(READ_HOLDING_REGISTERS, frame[2])
    if frame[1] != READ_HOLDING_REGISTERS:
        raise CodecError(f"function 0x{frame[1]:02X} in answer to 0x03", "garbage")
    if frame[2] != 2 * count:
        raise CodecError(f"byte count {frame[2]}, expected {2 * count}", "length")
    if len(frame) < response_length(count):
        raise CodecError(f"{len(frame)} of {response_length(count)} bytes", "truncated")
    if not crc_ok(frame[: response_length(count)]):
        raise CodecError("response CRC mismatch", "crc")
    return list(struct.unpack(f">{count}H", frame[3 : 3 + 2 * count]))


def registers_to_counts(registers: Sequence[int], width_bits: int, word_order: str) -> int:
    """Position in counts from one (16 bit) or two (32 bit, high word first if "big") registers."""
    if width_bits == 16:
        return registers[0]
    high, low = registers[:2] if word_order == "big" else registers[1::-1]
    return high << 16 | low


def counts_to_registers(counts: int, width_bits: int, word_order: str) -> list[int]:
    if width_bits == 16:
        return [counts & 0xFFFF]
    words = [counts >> 16 & 0xFFFF, counts & 0xFFFF]
    return words if word_order == "big" else words[::-1]


def char_bits(parity: str, stopbits: int) -> int:
    """Bits per character on the line: start, 8 data, parity if any, stop bits (11 for 8E1)."""
    return 1 + 8 + (0 if parity == "N" else 1) + stopbits


def silent_interval_s(baudrate: int, bits_per_char: int = 11) -> float:
    """t3.5, the silence that ends a frame: 3.5 characters, fixed 1.75 ms above 19200 baud."""
    if baudrate > 19200:
        return 1.75e-3
    return 3.5 * bits_per_char / baudrate


def poll_time_s(baudrate: int, count: int, bits_per_char: int = 11, n_encoders: int = 6) -> float:
    """Shortest time to poll ``n_encoders``: request and response bytes plus two t3.5 gaps each.

    The servers' turnaround time is taken as zero, so this is the line's theoretical limit.
    """
    chars = 8 + response_length(count)
    per_encoder = chars * bits_per_char / baudrate + 2 * silent_interval_s(baudrate, bits_per_char)
    return n_encoders * per_encoder
