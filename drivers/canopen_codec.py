"""CANopen (CiA 301) and encoder profile (CiA 406) frames as plain bytes: no python-can here.

Only the frames an encoder arm needs: NMT, SYNC with counter, TPDO1 carrying position 0x6004,
heartbeat, EMCY, expedited SDO upload and download, and the TPDO1 and store objects that
``armcal encoders --scan`` and ``--commission`` read and write. Functions take and return
``(cob_id, data)`` so the simulator and the driver share one codec and tests can compare with
byte vectors from the spec.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

# COB-ID bases of the CiA 301 predefined connection set.
NMT_COB_ID = 0x000
SYNC_COB_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
SDO_TX_BASE = 0x580  # server -> client (the encoder answers)
SDO_RX_BASE = 0x600  # client -> server (the appliance asks)
HEARTBEAT_BASE = 0x700

# CiA 301 objects.
OD_DEVICE_TYPE = 0x1000  # UNSIGNED32: profile number in the low 16 bits
OD_STORE = 0x1010  # :1 = "save" stores all parameters
OD_HEARTBEAT_TIME = 0x1017  # UNSIGNED16, ms
OD_IDENTITY = 0x1018  # :1 vendor, :2 product, :3 revision, :4 serial number
OD_TPDO1_COMM = 0x1800  # :1 COB-ID (bit 31: invalid), :2 transmission type, :5 event timer
OD_TPDO1_MAPPING = 0x1A00  # :0 count, :1.. entries (index << 16 | sub << 8 | bits)
#: 0x1800:1 bit 31: the PDO does not exist (is invalid).
PDO_INVALID = 1 << 31
#: 0x1010:1 = "save" (ASCII, little endian): store all parameters.
STORE_SIGNATURE = 0x65766173
#: The CiA 406 position as TPDO1 maps it: 0x6004:00, 32 bits.
POSITION_MAPPING = 0x60040020
#: Device profile number of encoders (0x1000 low 16 bits).
PROFILE_ENCODER = 406

# CiA 406 objects.
OD_POSITION = 0x6004
OD_RESOLUTION = 0x6001  # measuring units per revolution, UNSIGNED32
OD_SERIAL_NUMBER = 0x650B  # UNSIGNED32

NMT_START = 0x01
NMT_STOP = 0x02
NMT_PRE_OPERATIONAL = 0x80
NMT_RESET_NODE = 0x81
NMT_RESET_COMMUNICATION = 0x82

NMT_STATES = {0x00: "boot-up", 0x04: "stopped", 0x05: "operational", 0x7F: "pre-operational"}
STATE_OPERATIONAL = 0x05
STATE_BOOTUP = 0x00
STATE_STOPPED = 0x04
STATE_PRE_OPERATIONAL = 0x7F

#: Largest SYNC counter overflow value CiA 301 allows (object 0x1019: 2..240).
SYNC_COUNTER_MAX = 240

EMCY_CLASSES = {
    0x00: "error reset or no error",
    0x10: "generic error",
    0x20: "current",
    0x30: "voltage",
    0x40: "temperature",
    0x50: "device hardware",
    0x60: "device software",
    0x70: "additional modules",
    0x80: "monitoring",
    0x90: "external error",
    0xF0: "additional functions",
    0xFF: "device specific",
}
EMCY_CODES = {
    0x0000: "error reset or no error",
    0x1000: "generic error",
    0x5000: "device hardware",
    0x8110: "CAN overrun (objects lost)",
    0x8120: "CAN in error passive mode",
    0x8130: "life guard or heartbeat error",
    0x8140: "recovered from bus off",
    0x8210: "PDO not processed due to length error",
}

#: SDO abort codes and their meaning (CiA 301 v4.2, table 22).
SDO_ABORT_CODES = {
    0x05030000: "toggle bit not alternated",
    0x05040000: "SDO protocol timed out",
    0x05040001: "client/server command specifier not valid or unknown",
    0x05040002: "invalid block size",
    0x05040003: "invalid sequence number",
    0x05040004: "CRC error",
    0x05040005: "out of memory",
    0x06010000: "unsupported access to an object",
    0x06010001: "attempt to read a write only object",
    0x06010002: "attempt to write a read only object",
    0x06020000: "object does not exist in the object dictionary",
    0x06040041: "object cannot be mapped to the PDO",
    0x06040042: "the number and length of the objects to be mapped would exceed the PDO length",
    0x06040043: "general parameter incompatibility",
    0x06040047: "general internal incompatibility in the device",
    0x06060000: "access failed due to a hardware error",
    0x06070010: "data type does not match, length of service parameter does not match",
    0x06070012: "data type does not match, length of service parameter too high",
    0x06070013: "data type does not match, length of service parameter too low",
    0x06090011: "sub-index does not exist",
    0x06090030: "invalid value for parameter (download only)",
    0x06090031: "value of parameter written too high (download only)",
    0x06090032: "value of parameter written too low (download only)",
    0x06090036: "maximum value is less than minimum value",
    0x060A0023: "resource not available: SDO connection",
    0x08000000: "general error",
    0x08000020: "data cannot be transferred or stored to the application",
    0x08000021: "data cannot be transferred or stored to the application because of local control",
    0x08000022: "data cannot be transferred or stored to the application because of the present "
    "device state",
    0x08000023: "object dictionary dynamic generation fails or no object dictionary is present",
    0x08000024: "no data available",
}


class CodecError(ValueError):
    """A frame does not decode; the driver turns this into a FrameError naming the joint."""


def nmt(command: int, node: int) -> tuple[int, bytes]:
    """NMT node control, e.g. ``nmt(NMT_START, 3) == (0x000, b"\\x01\\x03")``; node 0 = all."""
    return NMT_COB_ID, bytes((command, node))


def decode_nmt(data: bytes) -> tuple[int, int]:
    if len(data) != 2:
        raise CodecError(f"NMT frame needs 2 bytes, got {len(data)}")
    return data[0], data[1]


def sync(counter: int | None = None) -> tuple[int, bytes]:
    """SYNC, optionally with the 1-byte counter (1..240) that lets TPDOs be matched to it."""
    if counter is None:
        return SYNC_COB_ID, b""
    if not 1 <= counter <= SYNC_COUNTER_MAX:
        raise ValueError(f"SYNC counter {counter} outside 1..{SYNC_COUNTER_MAX}")
    return SYNC_COB_ID, bytes((counter,))


def decode_sync(data: bytes) -> int | None:
    """The SYNC counter, or None for a SYNC without one."""
    if len(data) == 0:
        return None
    if len(data) != 1 or not 1 <= data[0] <= SYNC_COUNTER_MAX:
        raise CodecError(f"bad SYNC data {data.hex(' ')}")
    return data[0]


def position_tpdo(node: int, counts: int) -> tuple[int, bytes]:
    """TPDO1 with the default CiA 406 mapping 0x1A00:01 = 0x60040020 (position, UNSIGNED32)."""
    return TPDO1_BASE + node, struct.pack("<I", counts & 0xFFFFFFFF)


def decode_position(data: bytes) -> int:
    """Position value in counts from a TPDO1 payload (4 bytes, little endian)."""
    if len(data) != 4:
        raise CodecError(f"position TPDO needs 4 bytes, got {len(data)}")
    return struct.unpack("<I", data)[0]


def heartbeat(node: int, state: int) -> tuple[int, bytes]:
    return HEARTBEAT_BASE + node, bytes((state,))


def decode_heartbeat(data: bytes) -> int:
    if len(data) != 1 or (data[0] & 0x7F) not in NMT_STATES:
        raise CodecError(f"bad heartbeat data {data.hex(' ')}")
    return data[0] & 0x7F  # bit 7 is the node-guarding toggle bit


@dataclass(frozen=True)
class Emcy:
    """A decoded emergency frame."""

    error_code: int
    error_register: int
    manufacturer: bytes

    @property
    def is_reset(self) -> bool:
        """Error code 0x0000: the node says its errors are gone."""
        return self.error_code == 0

    def describe(self) -> str:
        high = self.error_code >> 8
        name = EMCY_CODES.get(self.error_code) or EMCY_CLASSES.get(
            0xFF if high == 0xFF else high & 0xF0, "unknown"
        )
        return f"EMCY 0x{self.error_code:04X} ({name}), error register 0x{self.error_register:02X}"


def emcy(
    node: int, error_code: int, error_register: int, manufacturer: bytes = b""
) -> tuple[int, bytes]:
    return EMCY_BASE + node, struct.pack("<HB5s", error_code, error_register, manufacturer)


def decode_emcy(data: bytes) -> Emcy:
    if len(data) != 8:
        raise CodecError(f"EMCY needs 8 bytes, got {len(data)}")
    code, register, manufacturer = struct.unpack("<HB5s", data)
    return Emcy(code, register, manufacturer)


def sdo_upload_request(node: int, index: int, subindex: int = 0) -> tuple[int, bytes]:
    """Initiate SDO upload (read), e.g. 0x6001:00 of node 3 -> 0x603 ``40 01 60 00 00 00 00 00``."""
    return SDO_RX_BASE + node, struct.pack("<BHB4x", 0x40, index, subindex)


def decode_sdo_upload_request(data: bytes) -> tuple[int, int]:
    if len(data) != 8 or data[0] != 0x40:
        raise CodecError(f"not an SDO upload request: {data.hex(' ')}")
    _, index, subindex = struct.unpack("<BHB4x", data)
    return index, subindex


def sdo_upload_response(node: int, index: int, subindex: int, value: bytes) -> tuple[int, bytes]:
    """Expedited upload response carrying 1 to 4 bytes (command 0x4F, 0x4B, 0x47 or 0x43)."""
    if not 1 <= len(value) <= 4:
        raise ValueError("an expedited SDO carries 1 to 4 bytes")
    command = 0x43 | (4 - len(value)) << 2
    return SDO_TX_BASE + node, struct.pack("<BHB", command, index, subindex) + value.ljust(4, b"\0")


def sdo_download_request(node: int, index: int, subindex: int, value: bytes) -> tuple[int, bytes]:
    """Expedited download (write) of 1 to 4 bytes, size indicated: command 0x2F, 0x2B, 0x27 or
    0x23; e.g. 0x1017 = 1000 ms on node 3 -> 0x603 ``2B 17 10 00 E8 03 00 00``."""
    if not 1 <= len(value) <= 4:
        raise ValueError("an expedited SDO carries 1 to 4 bytes")
    command = 0x23 | (4 - len(value)) << 2
    return SDO_RX_BASE + node, struct.pack("<BHB", command, index, subindex) + value.ljust(4, b"\0")


def decode_sdo_download_response(data: bytes, index: int, subindex: int) -> None:
    """Check an answer to a download of (index, subindex): 0x60 is success.

    :raises SdoAbort: the node refused the write.
    :raises CodecError: not an answer to this download.
    """
    command = _sdo_answer(data, index, subindex)
    if command != 0x60:
        raise CodecError(f"SDO command 0x{command:02X} is not a download response")


def _sdo_answer(data: bytes, index: int, subindex: int) -> int:
    """The command byte of an SDO answer to (index, subindex); raises its abort."""
    if len(data) != 8:
        raise CodecError(f"SDO frame needs 8 bytes, got {len(data)}")
    command, got_index, got_sub = struct.unpack_from("<BHB", data)
    if (got_index, got_sub) != (index, subindex):
        raise CodecError(f"SDO answer for 0x{got_index:04X}:{got_sub:02X}, not ours")
    if command == 0x80:
        raise SdoAbort(struct.unpack_from("<I", data, 4)[0])
    return command


def sdo_abort(node: int, index: int, subindex: int, abort_code: int) -> tuple[int, bytes]:
    return SDO_TX_BASE + node, struct.pack("<BHBI", 0x80, index, subindex, abort_code)


class SdoAbort(Exception):
    """The node refused the SDO; ``abort_code`` as in CiA 301."""

    def __init__(self, abort_code: int):
        self.abort_code = abort_code
        text = SDO_ABORT_CODES.get(abort_code, "unknown abort code")
        super().__init__(f"SDO abort 0x{abort_code:08X} ({text})")


def decode_sdo_upload_response(data: bytes, index: int, subindex: int) -> bytes:
    """The value bytes of an expedited upload response to (index, subindex).

    :raises SdoAbort: the node aborted the transfer.
    :raises CodecError: not an expedited answer to this object.
    """
    command = _sdo_answer(data, index, subindex)
    if command & 0xE3 != 0x43:
        raise CodecError(f"SDO command 0x{command:02X} is not an expedited upload response")
    size = 4 - (command >> 2 & 0x3)
    return bytes(data[4 : 4 + size])


# LSS (CiA 305): the master asks on 0x7E5, slaves answer on 0x7E4; 8 bytes, command first.
LSS_MASTER_COB_ID = 0x7E5
LSS_SLAVE_COB_ID = 0x7E4
LSS_SWITCH_STATE_GLOBAL = 0x04  # data[1]: 0 waiting, 1 configuration (no answer)
LSS_CONFIGURE_NODE_ID = 0x11  # data[1]: the new node-ID; answer data[1]: error code
LSS_STORE_CONFIGURATION = 0x17  # answer data[1]: error code
LSS_INQUIRE_NODE_ID = 0x5E  # answer data[1]: the node-ID (0xFF: none)
#: Error codes of the LSS answers, by command (CiA 305).
LSS_ERRORS = {
    LSS_CONFIGURE_NODE_ID: {1: "node-ID out of range"},
    LSS_STORE_CONFIGURATION: {
        1: "store configuration not supported",
        2: "storage media access error",
    },
}


def lss(command: int, value: int = 0) -> tuple[int, bytes]:
    """An LSS master request, e.g. configure node-ID 9: 0x7E5 ``11 09 00 00 00 00 00 00``."""
    return LSS_MASTER_COB_ID, bytes((command, value)).ljust(8, b"\0")


def decode_lss_answer(data: bytes, command: int) -> int:
    """The second byte of an LSS slave answer to ``command`` (error code, or node-ID).

    :raises CodecError: not an answer to that command.
    """
    if len(data) != 8 or data[0] != command:
        raise CodecError(f"not an LSS answer to 0x{command:02X}: {data.hex(' ')}")
    return data[1]


# SocketCAN error frame classes (linux/can/error.h), carried in the error frame's CAN ID.
CAN_ERR_CLASSES = {
    0x001: "TX timeout",
    0x002: "lost arbitration",
    0x004: "controller problem",
    0x008: "protocol violation",
    0x010: "transceiver status",
    0x020: "no ACK on transmission",
    0x040: "bus-off",
    0x080: "bus error",
    0x100: "controller restarted",
}
CAN_ERR_BUSOFF = 0x040
CAN_ERR_CTRL = {
    0x01: "RX buffer overflow",
    0x02: "TX buffer overflow",
    0x04: "RX error warning",
    0x08: "TX error warning",
    0x10: "RX error passive",
    0x20: "TX error passive",
    0x40: "back to error active",
}


def describe_error_frame(can_id: int, data: bytes) -> tuple[str, bool]:
    """A SocketCAN error frame as text, and whether it means bus-off."""
    classes = [name for bit, name in CAN_ERR_CLASSES.items() if can_id & bit]
    if can_id & 0x004 and len(data) > 1:
        classes += [name for bit, name in CAN_ERR_CTRL.items() if data[1] & bit]
    return "CAN error frame: " + (", ".join(classes) or "unspecified"), bool(
        can_id & CAN_ERR_BUSOFF
    )
