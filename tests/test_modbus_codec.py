"""Modbus RTU frames against the examples of the Modbus documents, not round trips."""

import pytest

from armcal.drivers import modbus_codec as mb


def test_crc16_modbus_check_value():
    # The CRC catalogue's check value of CRC-16/MODBUS over ASCII "123456789".
    assert mb.crc16_modbus(b"123456789") == 0x4B37


def test_read_request_classic_example():
    # Address 1, function 0x03, start 0x0000, 10 registers; CRC low byte first: C5 CD.
    assert mb.read_request(1, 0x0000, 10) == bytes.fromhex("01 03 00 00 00 0A C5 CD")
    # Address 17 reads 3 registers from 0x006B (the Modbus spec's 0x03 example, over RTU).
    assert mb.read_request(0x11, 0x006B, 3) == bytes.fromhex("11 03 00 6B 00 03 76 87")
    assert mb.decode_read_request(bytes.fromhex("11 03 00 6B 00 03 76 87")) == (17, 0x6B, 3)
    with pytest.raises(mb.CodecError) as err:
        mb.decode_read_request(bytes.fromhex("11 03 00 6B 00 03 76 88"))
    assert err.value.code == "crc"


def test_read_response_example():
    frame = bytes.fromhex("11 03 06 AE 41 56 52 43 40 49 AD")
    assert mb.read_response(0x11, [0xAE41, 0x5652, 0x4340]) == frame
    assert mb.decode_response(frame, 0x11, 3) == [0xAE41, 0x5652, 0x4340]


def test_exception_response_illegal_data_address():
    frame = bytes.fromhex("01 83 02 C0 F1")
    assert mb.exception_response(1, 0x03, 0x02) == frame
    with pytest.raises(mb.ModbusException, match="illegal data address") as err:
        mb.decode_response(frame, 1, 3)
    assert err.value.exception_code == 2


@pytest.mark.parametrize(
    ("frame", "code"),
    [
        ("11 03 06 AE 41 56 52 43 40 49 AE", "crc"),
        ("12 03 06 AE 41 56 52 43 40 49 AD", "garbage"),
        ("11 04 06 AE 41 56 52 43 40 49 AD", "garbage"),
        ("11 03 04 AE 41 56 52 43 40 49 AD", "length"),
        ("11 03 06 AE 41 56", "truncated"),
        ("11 03", "truncated"),
        ("01 83 02 C0 F2", "crc"),
    ],
)
def test_bad_responses(frame, code):
    with pytest.raises(mb.CodecError) as err:
        mb.decode_response(bytes.fromhex(frame), 0x11 if frame[:2] != "01" else 1, 3)
    assert err.value.code == code


def test_position_word_order():
    assert mb.registers_to_counts([0x0001, 0x2345], 32, "big") == 0x00012345
    assert mb.registers_to_counts([0x2345, 0x0001], 32, "little") == 0x00012345
    assert mb.registers_to_counts([0xBEEF, 0x0001], 16, "big") == 0xBEEF
    assert mb.counts_to_registers(0x00012345, 32, "little") == [0x2345, 0x0001]


def test_line_timing_per_serial_line_spec():
    # Modbus over serial line 2.5.1.1: t3.5 = 3.5 characters; above 19200 baud fixed 1.75 ms.
    assert mb.char_bits("E", 1) == 11 and mb.char_bits("N", 2) == 11 and mb.char_bits("N", 1) == 10
    assert mb.silent_interval_s(9600) == pytest.approx(3.5 * 11 / 9600)  # 4.01 ms
    assert mb.silent_interval_s(19200) == pytest.approx(2.005e-3, rel=1e-3)
    assert mb.silent_interval_s(115200) == 1.75e-3
    # Six encoders, 3 registers: (8 + 11) chars * 11 bits / 115200 + 2 * 1.75 ms each.
    assert mb.poll_time_s(115200, 3) == pytest.approx(6 * (19 * 11 / 115200 + 3.5e-3))
