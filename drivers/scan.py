"""Find the encoders on a bus: which node IDs (CAN) or addresses (Modbus) answer, and what they are.

CAN: listen for boot-ups and heartbeats while probing every node ID 1..127 by expedited SDO
upload of 0x1000 (device type), all requests at once, then every node that answered is read in
parallel rounds, one SDO per node at a time (a node serves one SDO transfer at a time):
identity 0x1018, resolution 0x6001, serial number 0x650B, heartbeat time 0x1017, TPDO1 0x1800
and its mapping 0x1A00. A full scan takes about a second plus the heartbeat listening time.
Modbus: addresses 1..247 are asked in turn for the position (and status) registers with a short
timeout; an exception answer is a device too.

Nothing here writes to a node (see :mod:`armcal.drivers.commission` for that).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import can

from armcal.drivers import canopen_codec as co
from armcal.drivers.base import N_JOINTS
from armcal.drivers.can_source import open_bus

#: Seconds to wait for SDO answers to one round (the first round, to every ID, waits it all).
SDO_TIMEOUT_S = 0.3
#: Seconds to listen for heartbeats (most encoders send one a second).
LISTEN_S = 1.2
ALL_NODE_IDS = range(1, 128)
ALL_MODBUS_ADDRESSES = range(1, 248)

#: What a scan reads of each node, in order, after 0x1000; the mapping entries follow.
_OBJECTS = (
    ("vendor", co.OD_IDENTITY, 1),
    ("product", co.OD_IDENTITY, 2),
    ("revision", co.OD_IDENTITY, 3),
    ("identity_serial", co.OD_IDENTITY, 4),
    ("resolution", co.OD_RESOLUTION, 0),
    ("serial_number", co.OD_SERIAL_NUMBER, 0),
    ("heartbeat_ms", co.OD_HEARTBEAT_TIME, 0),
    ("tpdo1_cob_id", co.OD_TPDO1_COMM, 1),
    ("tpdo1_type", co.OD_TPDO1_COMM, 2),
    ("tpdo1_count", co.OD_TPDO1_MAPPING, 0),
)
#: 0x1A00 holds at most this many entries we read back.
MAX_MAPPED = 8


def transmission_type_text(kind: int) -> str:
    """What a TPDO transmission type (0x1800:2) means (CiA 301 7.5.2.35)."""
    if kind == 0:
        return "synchronous, acyclic"
    if 1 <= kind <= 240:
        return "every SYNC" if kind == 1 else f"every {kind}th SYNC"
    if kind in (252, 253):
        return "on RTR only"
    if kind in (254, 255):
        return "event-driven"
    return "reserved"


@dataclass
class CanNode:
    """One node ID that answered, as read from its object dictionary (None: not readable)."""

    node: int
    device_type: int | None = None
    vendor: int | None = None
    product: int | None = None
    revision: int | None = None
    identity_serial: int | None = None
    resolution: int | None = None
    serial_number: int | None = None
    heartbeat_ms: int | None = None
    tpdo1_cob_id: int | None = None
    tpdo1_type: int | None = None
    tpdo1_count: int | None = None
    tpdo1_mapping: list[int] = field(default_factory=list)
    #: NMT state of its latest heartbeat or boot-up ("operational", ...), None if none heard.
    nmt_state: str | None = None
    #: Answers to the first probe: more than one means devices share this ID.
    answers: int = 0
    #: Why armcal cannot read it as one of its six encoders (empty: it can).
    problems: list[str] = field(default_factory=list)

    @property
    def suitable(self) -> bool:
        return not self.problems

    def judge(self) -> None:
        """Fill ``problems``: what stops armcal reading this node as is."""
        p = self.problems
        p.clear()
        if self.answers > 1:
            p.append(f"{self.answers} devices answer as node {self.node}: give each its own ID")
        if self.device_type is None or self.device_type & 0xFFFF != co.PROFILE_ENCODER:
            shown = "unreadable" if self.device_type is None else f"0x{self.device_type:08X}"
            p.append(f"device type {shown} is not a CiA 406 encoder")
        if self.resolution is None:
            p.append("resolution 0x6001 unreadable")
        cob_id = self.tpdo1_cob_id
        if cob_id is None:
            p.append("TPDO1 0x1800 unreadable")
        elif cob_id & co.PDO_INVALID:
            p.append("TPDO1 is switched off (0x1800:1 bit 31 set)")
        elif cob_id & 0x7FF != co.TPDO1_BASE + self.node:
            p.append(
                f"TPDO1 on COB-ID 0x{cob_id & 0x7FF:03X}, armcal listens on "
                f"0x{co.TPDO1_BASE + self.node:03X}"
            )
        if self.tpdo1_type is not None and self.tpdo1_type != 1:
            p.append(
                f"TPDO1 transmission type {self.tpdo1_type} "
                f"({transmission_type_text(self.tpdo1_type)}), armcal needs 1 (every SYNC)"
            )
        if self.tpdo1_count is not None and self.tpdo1_mapping != [co.POSITION_MAPPING]:
            mapped = ", ".join(f"0x{m:08X}" for m in self.tpdo1_mapping) or "nothing"
            p.append(f"TPDO1 maps {mapped}, armcal needs 0x60040020 (position) alone")
        if self.heartbeat_ms == 0:
            p.append("heartbeat off (0x1017 = 0): armcal would flag it late")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self) | {"suitable": self.suitable}


@dataclass
class CanScan:
    """What answered on one CAN bus."""

    interface: str
    channel: str
    nodes: list[CanNode]
    #: Node IDs heard (heartbeat, boot-up) that did not answer the SDO probe.
    heard_only: dict[int, str]
    elapsed_s: float

    @property
    def suitable(self) -> list[CanNode]:
        return [n for n in self.nodes if n.suitable]

    @property
    def duplicates(self) -> list[int]:
        return [n.node for n in self.nodes if n.answers > 1]

    @property
    def gaps(self) -> list[int]:
        """IDs missing between the lowest and highest node found."""
        return _gaps(n.node for n in self.nodes)

    def verdict(self) -> list[str]:
        """What is wrong, for a technician; empty when six suitable nodes answered."""
        return _verdict(len(self.nodes), len(self.suitable), self.duplicates, "node")

    def to_dict(self) -> dict[str, Any]:
        return {
            "transport": "can",
            "interface": self.interface,
            "channel": self.channel,
            "nodes": [n.to_dict() for n in self.nodes],
            "heard_only": {str(k): v for k, v in self.heard_only.items()},
            "duplicates": self.duplicates,
            "gaps": self.gaps,
            "verdict": self.verdict(),
            "elapsed_s": round(self.elapsed_s, 3),
        }


def _gaps(found: Iterable[int]) -> list[int]:
    ids = sorted(set(found))
    return [i for i in range(ids[0], ids[-1] + 1) if i not in ids] if ids else []


def _verdict(found: int, suitable: int, duplicates: Sequence[int], what: str) -> list[str]:
    lines = []
    if not found:
        lines.append(
            f"no {what} answered: check the bit rate or baud rate, the wiring and "
            "termination, and that the interface is up"
        )
    elif suitable < N_JOINTS:
        lines.append(f"{suitable} suitable {what}s of {found} found; armcal needs {N_JOINTS}")
    elif suitable > N_JOINTS:
        lines.append(f"{suitable} suitable {what}s: choose six with --joints")
    if duplicates:
        lines.append(f"IDs answered by more than one device: {', '.join(map(str, duplicates))}")
    return lines


def scan_can(
    interface: str,
    channel: str,
    *,
    node_ids: Iterable[int] = ALL_NODE_IDS,
    sdo_timeout_s: float = SDO_TIMEOUT_S,
    listen_s: float = LISTEN_S,
    **bus_options: Any,
) -> CanScan:
    """Probe ``node_ids`` on one bus and read what every node that answers is.

    :raises DriverInitError: the bus cannot be opened.
    """
    started_s = time.monotonic()
    bus = open_bus(interface, channel, **bus_options)
    try:
        prober = SdoRounds(bus, sdo_timeout_s)
        probe: dict[int, tuple[int, int, bytes | None]] = {
            n: (co.OD_DEVICE_TYPE, 0, None) for n in node_ids
        }
        first = prober.round(probe, wait_all=True)  # an abort is an answer: a node is there
        nodes = {n: CanNode(n, answers=len(out)) for n, out in first.items() if out}
        for n, node in nodes.items():
            node.device_type = next((v for v in first[n] if isinstance(v, int)), None)
        for name, index, sub in _OBJECTS:
            got = prober.read({n: (index, sub) for n in nodes})
            for n, answers in got.items():
                setattr(nodes[n], name, answers[0] if answers else None)
        for sub in range(1, MAX_MAPPED + 1):
            want = {
                n: (co.OD_TPDO1_MAPPING, sub)
                for n, v in nodes.items()
                if (v.tpdo1_count or 0) >= sub
            }
            for n, answers in prober.read(want).items():
                if answers:
                    nodes[n].tpdo1_mapping.append(answers[0])
        prober.listen(started_s + listen_s - time.monotonic())
    finally:
        bus.shutdown()
    for node in nodes.values():
        node.nmt_state = prober.states.get(node.node)
        node.judge()
    heard_only = {n: s for n, s in prober.states.items() if n not in nodes}
    return CanScan(
        interface,
        channel,
        [nodes[n] for n in sorted(nodes)],
        heard_only,
        time.monotonic() - started_s,
    )


#: What one SDO transfer came to: the value read (0 for a write), or the node's abort.
Outcome = int | co.SdoAbort


class SdoRounds:
    """Expedited SDO transfers to many nodes at once, one per node at a time (a node serves one
    transfer at a time), hearing heartbeats meanwhile: the scan's reads, the commissioning's
    writes."""

    def __init__(self, bus: can.BusABC, timeout_s: float = SDO_TIMEOUT_S) -> None:
        self.bus, self.timeout_s = bus, timeout_s
        #: NMT state of each node's latest heartbeat or boot-up.
        self.states: dict[int, str] = {}

    def round(
        self, want: dict[int, tuple[int, int, bytes | None]], *, wait_all: bool = False
    ) -> dict[int, list[Outcome]]:
        """Read (value None) or write (value bytes) one object of every node in ``want``; the
        outcomes answered, per node (several when devices share an ID, none without an
        answer). ``wait_all`` waits the whole timeout (who is there is not known yet); else a
        round ends when every node answered."""
        answers: dict[int, list[Outcome]] = {n: [] for n in want}
        pending = set(want)
        for node, (index, sub, value) in want.items():
            if value is None:
                cob_id, data = co.sdo_upload_request(node, index, sub)
            else:
                cob_id, data = co.sdo_download_request(node, index, sub, value)
            self.bus.send(can.Message(arbitration_id=cob_id, data=data, is_extended_id=False))
        deadline_s = time.monotonic() + self.timeout_s
        while (pending or wait_all) and (left_s := deadline_s - time.monotonic()) > 0:
            msg = self.bus.recv(left_s)
            if msg is None or msg.is_error_frame or msg.is_extended_id:
                continue
            node = msg.arbitration_id - co.SDO_TX_BASE
            if node not in want:
                self._heard(msg)
                continue
            index, sub, value = want[node]
            try:
                if value is None:
                    read = co.decode_sdo_upload_response(bytes(msg.data), index, sub)
                    outcome: Outcome = int.from_bytes(read, "little")
                else:
                    co.decode_sdo_download_response(bytes(msg.data), index, sub)
                    outcome = 0
            except co.CodecError:  # a late answer to an earlier round
                continue
            except co.SdoAbort as abort:
                outcome = abort
            pending.discard(node)
            answers[node].append(outcome)
        return answers

    def read(self, want: dict[int, tuple[int, int]], **kwargs: bool) -> dict[int, list[int]]:
        """The values read, per node (aborts and silence: none)."""
        got = self.round({n: (i, s, None) for n, (i, s) in want.items()}, **kwargs)
        return {n: [v for v in out if isinstance(v, int)] for n, out in got.items()}

    def listen(self, for_s: float) -> None:
        deadline_s = time.monotonic() + for_s
        while (left_s := deadline_s - time.monotonic()) > 0:
            msg = self.bus.recv(left_s)
            if msg is not None and not msg.is_error_frame and not msg.is_extended_id:
                self._heard(msg)

    def _heard(self, msg: can.Message) -> None:
        if msg.arbitration_id & 0x780 == co.HEARTBEAT_BASE and len(msg.data) == 1:
            node = msg.arbitration_id & 0x7F
            state = msg.data[0] & 0x7F
            if node and state in co.NMT_STATES:
                self.states[node] = co.NMT_STATES[state]


@dataclass
class ModbusDevice:
    """One Modbus address that answered."""

    address: int
    #: Position in counts from the configured registers, None when it answered an exception.
    position: int | None = None
    status: int | None = None
    #: Modbus exception code of its answer (e.g. 2: illegal data address), None if none.
    exception: int | None = None

    @property
    def suitable(self) -> bool:
        return self.position is not None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self) | {"suitable": self.suitable}


@dataclass
class ModbusScan:
    """What answered on one RS-485 line."""

    port: str
    baudrate: int
    parity: str
    devices: list[ModbusDevice]
    #: Addresses whose answer did not decode (another baud rate or parity? two devices?).
    garbled: list[int]
    elapsed_s: float

    @property
    def suitable(self) -> list[ModbusDevice]:
        return [d for d in self.devices if d.suitable]

    @property
    def gaps(self) -> list[int]:
        return _gaps(d.address for d in self.devices)

    def verdict(self) -> list[str]:
        lines = _verdict(len(self.devices), len(self.suitable), [], "address")
        if self.garbled:
            lines.append(
                f"garbled answers from {', '.join(map(str, self.garbled))}: check the baud rate "
                "and parity, and that no two devices share an address"
            )
        return lines

    def to_dict(self) -> dict[str, Any]:
        return {
            "transport": "serial",
            "port": self.port,
            "baudrate": self.baudrate,
            "parity": self.parity,
            "devices": [d.to_dict() for d in self.devices],
            "garbled": self.garbled,
            "gaps": self.gaps,
            "verdict": self.verdict(),
            "elapsed_s": round(self.elapsed_s, 3),
        }


def scan_modbus(
    *,
    addresses: Iterable[int] = ALL_MODBUS_ADDRESSES,
    response_timeout_s: float = 0.01,
    **line: Any,
) -> ModbusScan:
    """Ask every address for the position (and status) registers, one after the other.

    :param line: :class:`~armcal.drivers.serial_source.ModbusEncoderSource` settings (port,
        baud rate, parity, register, width, word order, status offset).
    :raises DriverInitError: the port cannot be opened.
    """
    from armcal.drivers.errors import EncoderFaultError, EncoderTimeoutError, FrameError
    from armcal.drivers.serial_source import ModbusEncoderSource

    started_s = time.monotonic()
    line.setdefault("counts_per_rev", 2)  # not used: the scan reports counts
    source = ModbusEncoderSource(response_timeout_s=response_timeout_s, **line)
    devices, garbled = [], []
    with source:
        for address in addresses:
            try:
                position, status = source.probe(address)
            except EncoderTimeoutError:
                continue
            except FrameError:
                garbled.append(address)
                continue
            except EncoderFaultError as err:  # an exception answer: a device is there
                devices.append(ModbusDevice(address, exception=err.error_code))
                continue
            devices.append(ModbusDevice(address, position=position, status=status))
    return ModbusScan(
        source.port, source.baudrate, source.parity, devices, garbled, time.monotonic() - started_s
    )
