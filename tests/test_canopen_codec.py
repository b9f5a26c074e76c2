"""CANopen frames against byte vectors written from CiA 301 and CiA 406, not round trips."""

import pytest

from armcal.drivers import canopen_codec as co


def test_nmt_start_node_3():
    # CiA 301 7.2.8.3.1.1: COB-ID 0x000, byte 0 command specifier 0x01 (start), byte 1 node.
    assert co.nmt(co.NMT_START, 3) == (0x000, bytes([0x01, 0x03]))
    assert co.decode_nmt(bytes([0x81, 0x00])) == (co.NMT_RESET_NODE, 0)


def test_sync_with_and_without_counter():
    # CiA 301 7.2.5: SYNC COB-ID 0x080, no data, or one byte counter when 0x1019 > 1.
    assert co.sync() == (0x080, b"")
    assert co.sync(17) == (0x080, bytes([0x11]))
    assert co.decode_sync(b"") is None
    assert co.decode_sync(bytes([240])) == 240
    for bad in (bytes([0]), bytes([241]), bytes([1, 2])):
        with pytest.raises(co.CodecError):
            co.decode_sync(bad)
    with pytest.raises(ValueError):
        co.sync(0)


def test_position_tpdo1_little_endian_unsigned32():
    # CiA 406: 0x6004 position value UNSIGNED32 mapped in TPDO1 (0x180 + node), little endian.
    assert co.position_tpdo(1, 0x00012345) == (0x181, bytes([0x45, 0x23, 0x01, 0x00]))
    assert co.decode_position(bytes([0xFF, 0xFF, 0x07, 0x00])) == 524287
    with pytest.raises(co.CodecError):
        co.decode_position(bytes([0x45, 0x23, 0x01]))


def test_heartbeat_states():
    # CiA 301 7.2.8.3.2.2: 0x700 + node, one byte: 0x00 boot-up, 0x04, 0x05, 0x7F.
    assert co.heartbeat(2, co.STATE_OPERATIONAL) == (0x702, bytes([0x05]))
    assert co.decode_heartbeat(bytes([0x7F])) == co.STATE_PRE_OPERATIONAL
    assert co.decode_heartbeat(bytes([0x85])) == co.STATE_OPERATIONAL  # node-guarding toggle bit
    with pytest.raises(co.CodecError):
        co.decode_heartbeat(bytes([0x33]))


def test_emcy_heartbeat_error_from_node_4():
    # CiA 301 7.2.7: 0x080 + node; error code (LE), error register 0x1001, 5 manufacturer bytes.
    frame = bytes([0x30, 0x81, 0x11, 0x00, 0x00, 0x00, 0x00, 0x00])
    assert co.emcy(4, 0x8130, 0x11) == (0x084, frame)
    emcy = co.decode_emcy(frame)
    assert (emcy.error_code, emcy.error_register, emcy.is_reset) == (0x8130, 0x11, False)
    assert "life guard or heartbeat error" in emcy.describe()
    assert co.decode_emcy(bytes(8)).is_reset
    assert "device specific" in co.decode_emcy(bytes([0x01, 0xFF, 0x80, 0, 0, 0, 0, 0])).describe()
    assert "temperature" in co.decode_emcy(bytes([0x10, 0x42, 0x08, 0, 0, 0, 0, 0])).describe()
    with pytest.raises(co.CodecError):
        co.decode_emcy(bytes(7))


def test_sdo_upload_resolution_of_node_3():
    # CiA 301 7.2.4.3.3: initiate upload request ccs=2 -> 0x40, index LE, sub-index, 4 reserved.
    assert co.sdo_upload_request(3, co.OD_RESOLUTION) == (
        0x603,
        bytes([0x40, 0x01, 0x60, 0x00, 0x00, 0x00, 0x00, 0x00]),
    )
    # Expedited response, 4 bytes given (0x43): 0x00080000 = 524288 counts per revolution.
    response = bytes([0x43, 0x01, 0x60, 0x00, 0x00, 0x00, 0x08, 0x00])
    assert co.sdo_upload_response(3, 0x6001, 0, (524288).to_bytes(4, "little")) == (
        0x583,
        response,
    )
    assert co.decode_sdo_upload_response(response, 0x6001, 0) == bytes([0, 0, 8, 0])
    # Two bytes given: 0x4B.
    assert co.decode_sdo_upload_response(bytes.fromhex("4b0b650034120000"), 0x650B, 0) == (
        bytes([0x34, 0x12])
    )


def test_sdo_abort_and_wrong_answer():
    abort = bytes([0x80, 0x0B, 0x65, 0x00, 0x00, 0x00, 0x02, 0x06])  # 0x06020000
    assert co.sdo_abort(5, 0x650B, 0, 0x06020000) == (0x585, abort)
    with pytest.raises(co.SdoAbort, match=r"0x06020000.*does not exist"):
        co.decode_sdo_upload_response(abort, 0x650B, 0)
    with pytest.raises(co.CodecError, match="not ours"):
        co.decode_sdo_upload_response(bytes.fromhex("4301600000000800"), 0x650B, 0)
    with pytest.raises(co.CodecError, match="not an expedited"):
        co.decode_sdo_upload_response(bytes.fromhex("4101600004000000"), 0x6001, 0)


def test_error_frames():
    # linux/can/error.h: class bits in the CAN ID, controller status in data[1].
    text, bus_off = co.describe_error_frame(0x040, bytes(8))
    assert bus_off and "bus-off" in text
    text, bus_off = co.describe_error_frame(0x004, bytes([0, 0x20, 0, 0, 0, 0, 0, 0]))
    assert not bus_off and "controller problem" in text and "TX error passive" in text


def test_sdo_download_heartbeat_of_node_3_and_its_answers():
    # CiA 301 expedited download, 2 bytes indicated: 0x2B; 1000 ms = E8 03.
    assert co.sdo_download_request(3, 0x1017, 0, (1000).to_bytes(2, "little")) == (
        0x603,
        bytes.fromhex("2b 17 10 00 e8 03 00 00"),
    )
    assert co.sdo_download_request(3, 0x1800, 2, b"\x01")[1][0] == 0x2F  # 1 byte
    assert co.sdo_download_request(3, 0x1010, 1, (0x65766173).to_bytes(4, "little"))[1] == (
        bytes.fromhex("23 10 10 01 73 61 76 65")  # "save"
    )
    co.decode_sdo_download_response(bytes.fromhex("60 17 10 00 00 00 00 00"), 0x1017, 0)
    with pytest.raises(co.SdoAbort, match=r"0x08000022 .*present device state"):
        co.decode_sdo_download_response(bytes.fromhex("80 00 1a 00 22 00 00 08"), 0x1A00, 0)
    with pytest.raises(co.CodecError, match="not a download response"):
        co.decode_sdo_download_response(bytes.fromhex("43 17 10 00 e8 03 00 00"), 0x1017, 0)


def test_lss_configure_node_id_and_its_answer():
    assert co.lss(co.LSS_CONFIGURE_NODE_ID, 9) == (0x7E5, bytes.fromhex("11 09 00 00 00 00 00 00"))
    assert co.decode_lss_answer(bytes.fromhex("11 00 00 00 00 00 00 00"), 0x11) == 0
    assert co.decode_lss_answer(bytes.fromhex("5e 05 00 00 00 00 00 00"), 0x5E) == 5
    with pytest.raises(co.CodecError):
        co.decode_lss_answer(bytes.fromhex("17 00 00 00 00 00 00 00"), 0x11)
