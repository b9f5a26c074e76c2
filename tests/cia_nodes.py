"""Test encoders written from the specifications, not from armcal's own codec or simulator.

Each node is a ``canopen.LocalNode`` (the canopen package's SDO server: an independent CiA 301
implementation) with a CiA 406 object dictionary, on its own python-can connection. What the
canopen package leaves to the application is written here from CiA 301 (v4.2, 7.5.2.35/36 for
PDOs, 7.5.2.13 for store) and CiA 406:

- NMT: boot-up heartbeat, pre-operational, start/stop, reset node and reset communication (both
  restore the stored communication parameters: nothing written and not stored survives).
- Heartbeat producer 0x1017 (canopen's NMT slave sends it).
- TPDO1: 0x1800 (1 COB-ID, bit 31 = invalid; 2 transmission type; 5 event timer) and mapping
  0x1A00. Type 1..240: sent after every n-th SYNC with the mapped objects latched at that SYNC;
  type 254/255: event-driven, sent by the event timer, no SYNC relation.
- The PDO rules: the COB-ID may change only while the PDO is invalid; the mapping only while
  the PDO is invalid, and its entries only while its count 0x1A00:0 is 0; only mappable objects
  (0x6004) fit, at most 64 bits; abort 0x06090030 (value range), 0x08000022 (device state),
  0x06040041 (cannot be mapped), 0x06040042 (exceeds the PDO length).
- Store 0x1010:1: only the signature "save" (0x65766173) stores; anything else aborts 0x08000020.
- LSS (CiA 305) slave: switch state global, inquire node-ID, configure node-ID (1..127, else
  error 1), store configuration; the stored ID is taken at the next reset (communication).

The position 0x6004 latched at a SYNC is a function of that SYNC's counter and the node
(:func:`position`), so a test can tell exactly which SYNC every angle comes from.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import canopen
from canopen import objectdictionary as od
from canopen.sdo import SdoAbortedError

SAVE = 0x65766173
DEVICE_TYPE_406 = 0x00010196  # CiA 406, single-turn absolute rotary encoder
POSITION_ENTRY = 0x60040020
#: The position's value range in counts.
CPR = 1 << 16

ABORT_VALUE_RANGE = 0x06090030
ABORT_DEVICE_STATE = 0x08000022
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_LENGTH = 0x06040042
ABORT_STORE = 0x08000020


def position(counter: int | None, node_id: int) -> int:
    """The counts node ``node_id`` latches at SYNC ``counter`` (1..240)."""
    return ((counter or 0) * 211 + node_id * 4099) % CPR


@dataclass
class Shipped:
    """How a node leaves the factory (its stored communication parameters)."""

    tpdo_type: int = 1
    mapping: Sequence[int] = (POSITION_ENTRY,)
    heartbeat_ms: int = 100
    event_timer_ms: int = 10
    tpdo_valid: bool = True
    serial: int = 0
    resolution: int = CPR


def _var(index: int, sub: int, kind: int, access: str, default: int, name: str) -> od.ODVariable:
    var = od.ODVariable(name, index, sub)
    var.data_type, var.access_type, var.default = kind, access, default
    if index == 0x6004:
        var.pdo_mappable = True
    return var


def dictionary(node_id: int, shipped: Shipped) -> od.ObjectDictionary:
    """A CiA 406 encoder's object dictionary with the shipped defaults."""
    d = od.ObjectDictionary()
    u8, u16, u32 = od.UNSIGNED8, od.UNSIGNED16, od.UNSIGNED32
    d.add_object(_var(0x1000, 0, u32, "ro", DEVICE_TYPE_406, "device type"))
    d.add_object(_var(0x1001, 0, u8, "ro", 0, "error register"))
    store = od.ODArray("store parameters", 0x1010)
    store.add_member(_var(0x1010, 0, u8, "const", 1, "highest sub-index"))
    store.add_member(_var(0x1010, 1, u32, "rw", 1, "save all parameters"))
    d.add_object(store)
    d.add_object(_var(0x1017, 0, u16, "rw", shipped.heartbeat_ms, "producer heartbeat time"))
    identity = od.ODRecord("identity", 0x1018)
    for sub, value in enumerate((4, 0x0000ABCD, 0x406, 0x00020003, shipped.serial)):
        identity.add_member(_var(0x1018, sub, u32 if sub else u8, "ro", value, f"identity {sub}"))
    d.add_object(identity)
    comm = od.ODRecord("TPDO1 communication", 0x1800)
    cob_id = 0x180 + node_id | (0 if shipped.tpdo_valid else 1 << 31)
    comm.add_member(_var(0x1800, 0, u8, "const", 5, "highest sub-index"))
    comm.add_member(_var(0x1800, 1, u32, "rw", cob_id, "COB-ID"))
    comm.add_member(_var(0x1800, 2, u8, "rw", shipped.tpdo_type, "transmission type"))
    comm.add_member(_var(0x1800, 3, u16, "rw", 0, "inhibit time"))
    comm.add_member(_var(0x1800, 5, u16, "rw", shipped.event_timer_ms, "event timer"))
    d.add_object(comm)
    mapping = od.ODRecord("TPDO1 mapping", 0x1A00)
    mapping.add_member(_var(0x1A00, 0, u8, "rw", len(shipped.mapping), "number of entries"))
    for sub in range(1, 9):
        entry = shipped.mapping[sub - 1] if sub <= len(shipped.mapping) else 0
        mapping.add_member(_var(0x1A00, sub, u32, "rw", entry, f"mapping {sub}"))
    d.add_object(mapping)
    d.add_object(_var(0x6001, 0, u32, "ro", shipped.resolution, "resolution"))
    d.add_object(_var(0x6004, 0, u32, "ro", 0, "position value"))
    d.add_object(_var(0x650B, 0, u32, "ro", shipped.serial, "serial number"))
    return d


_COMM_OBJECTS = [(0x1017, 0), (0x1800, 1), (0x1800, 2), (0x1800, 3), (0x1800, 5)]
_COMM_OBJECTS += [(0x1A00, s) for s in range(9)]


class CiaEncoder:
    """One CiA 406 encoder node on a :class:`CiaBus`."""

    def __init__(self, bus: CiaBus, node_id: int, shipped: Shipped) -> None:
        self.bus = bus
        self.node_id = node_id
        self.node = canopen.LocalNode(node_id, dictionary(node_id, shipped))
        self.node.add_write_callback(self._check_write)
        self.node.add_read_callback(self._read)
        #: The stored communication parameters (restored by a reset), as raw bytes.
        self.stored: dict[tuple[int, int], bytes] = {}
        self.stores = 0
        self._latched = 0
        self._syncs = 0
        self._next_event_s = 0.0

    # --- object access ----------------------------------------------------------------------

    def raw(self, index: int, sub: int = 0) -> int:
        return int.from_bytes(self.node.get_data(index, sub), "little")

    def _read(self, *, index: int, **_: object) -> int | None:
        return self._latched if index == 0x6004 else None

    def _check_write(self, *, index: int, subindex: int, data: bytes, **_: object) -> None:
        value = int.from_bytes(data, "little")
        valid = not self.raw(0x1800, 1) >> 31
        if index == 0x1800 and subindex == 1:
            if valid and not value >> 31 and value & 0x1FFFFFFF != self.raw(0x1800, 1) & 0x1FFFFFFF:
                raise SdoAbortedError(ABORT_VALUE_RANGE)  # COB-ID changed while valid
            if not value >> 31 and self.raw(0x1A00, 0) and not self._mapping_fits():
                raise SdoAbortedError(ABORT_PDO_LENGTH)
        elif index == 0x1800 and subindex == 2:
            if not (value <= 240 or value >= 252):
                raise SdoAbortedError(ABORT_VALUE_RANGE)
        elif index == 0x1A00:
            if valid:
                raise SdoAbortedError(ABORT_DEVICE_STATE)  # mapping while the PDO is valid
            if subindex == 0:
                self._check_count(value)
            elif self.raw(0x1A00, 0):
                raise SdoAbortedError(ABORT_DEVICE_STATE)  # an entry while the count is not 0
            elif value and value != POSITION_ENTRY:
                raise SdoAbortedError(ABORT_NOT_MAPPABLE)
        elif index == 0x1010 and subindex == 1:
            if value != SAVE:
                raise SdoAbortedError(ABORT_STORE)
            self.stored = {key: self.node.get_data(*key) for key in _COMM_OBJECTS}
            self.stores += 1

    def _check_count(self, count: int) -> None:
        if count > 8:
            raise SdoAbortedError(ABORT_VALUE_RANGE)
        entries = [self.raw(0x1A00, s) for s in range(1, count + 1)]
        if any(e != POSITION_ENTRY for e in entries):
            raise SdoAbortedError(ABORT_NOT_MAPPABLE)
        if sum(e & 0xFF for e in entries) > 64:
            raise SdoAbortedError(ABORT_PDO_LENGTH)

    def _mapping_fits(self) -> bool:
        return sum(self.raw(0x1A00, s) & 0xFF for s in range(1, self.raw(0x1A00, 0) + 1)) <= 64

    # --- NMT, SYNC and the TPDO -------------------------------------------------------------

    def boot(self) -> None:
        """Power on or reset: stored parameters back, boot-up, pre-operational."""
        self.node.data_store = {}
        for (index, sub), data in self.stored.items():
            self.node.data_store.setdefault(index, {})[sub] = data
        self.node.nmt.send_command(0x81)  # initialising: sends the boot-up frame
        self.node.nmt.send_command(0x80)  # pre-operational: starts the 0x1017 heartbeat
        self._syncs = 0

    def on_nmt(self, command: int, target: int) -> None:
        if target in (0, self.node_id) and command in (0x81, 0x82):
            self.boot()

    @property
    def operational(self) -> bool:
        return self.node.nmt.state == "OPERATIONAL"

    def _tpdo(self) -> tuple[int, int] | None:
        """(COB-ID, transmission type) of a valid TPDO1, else None."""
        cob_id = self.raw(0x1800, 1)
        if cob_id >> 31 or not self.operational:
            return None
        return cob_id & 0x7FF, self.raw(0x1800, 2)

    def _payload(self) -> bytes:
        entries = [self.raw(0x1A00, s) for s in range(1, self.raw(0x1A00, 0) + 1)]
        return b"".join(struct.pack("<I", self._latched) for e in entries if e == POSITION_ENTRY)

    def on_sync(self, counter: int | None) -> None:
        tpdo = self._tpdo()
        self._latched = position(counter, self.node_id)
        if tpdo is None or not 1 <= tpdo[1] <= 240:
            return
        self._syncs += 1
        if self._syncs % tpdo[1] == 0:
            self.bus.send(tpdo[0], self._payload())

    def tick(self, now_s: float) -> None:
        """Event-driven TPDO (types 254, 255) by the event timer 0x1800:5."""
        tpdo = self._tpdo()
        timer_ms = self.raw(0x1800, 5)
        if tpdo is None or tpdo[1] < 254 or not timer_ms or now_s < self._next_event_s:
            return
        self._next_event_s = now_s + timer_ms / 1000
        self.bus.send(tpdo[0], self._payload())


class CiaBus:
    """Encoder nodes sharing one python-can connection (their own, not the appliance's)."""

    def __init__(self, interface: str, channel: str, nodes: dict[int, Shipped]) -> None:
        self.network = canopen.Network()
        self.network.connect(interface=interface, channel=channel)
        self.encoders = {n: CiaEncoder(self, n, shipped) for n, shipped in nodes.items()}
        for encoder in self.encoders.values():
            self.network.add_node(encoder.node)
        self.network.subscribe(0x000, self._on_nmt)
        self.network.subscribe(0x080, self._on_sync)
        self.network.subscribe(0x7E5, self._on_lss)
        self._lss_configuring = False
        #: node-ID each encoder was given by LSS and not yet taken, by its current ID.
        self._pending_ids: dict[int, int] = {}
        self._stored_ids: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cia-nodes", daemon=True)
        for encoder in self.encoders.values():
            encoder.boot()
        self._thread.start()

    def send(self, cob_id: int, data: bytes) -> None:
        self.network.send_message(cob_id, data)

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        for node_id, encoder in list(self.encoders.items()):
            resets = data[0] in (0x81, 0x82) and data[1] in (0, node_id)
            stored = self._stored_ids.pop(node_id, None) if resets else None
            if stored is not None and stored != node_id:
                self._renumber(encoder, stored)
            else:
                encoder.on_nmt(data[0], data[1])

    def _renumber(self, encoder: CiaEncoder, new_id: int) -> None:
        """The encoder takes its stored node-ID at a reset: a fresh node on the new ID."""
        del self.network[encoder.node_id]
        encoder.node.nmt.stop_heartbeat()
        del self.encoders[encoder.node_id]
        renumbered = CiaEncoder(self, new_id, Shipped(serial=encoder.raw(0x650B)))
        self.encoders[new_id] = renumbered
        self.network.add_node(renumbered.node)
        renumbered.boot()

    def _on_lss(self, can_id: int, data: bytearray, timestamp: float) -> None:
        command, value = data[0], data[1]
        if command == 0x04:
            self._lss_configuring = value == 1
            return
        if not self._lss_configuring:
            return
        for node_id in self.encoders:  # every device answers a global service
            if command == 0x5E:
                answer = node_id
            elif command == 0x11:
                answer = 0 if 1 <= value <= 127 else 1
                if not answer:
                    self._pending_ids[node_id] = value
            elif command == 0x17:
                answer = 0
                if node_id in self._pending_ids:
                    self._stored_ids[node_id] = self._pending_ids.pop(node_id)
            else:
                continue
            self.send(0x7E4, bytes((command, answer)).ljust(8, b"\0"))

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        counter = data[0] if data else None
        for encoder in self.encoders.values():
            encoder.on_sync(counter)

    def _run(self) -> None:
        while not self._stop.wait(0.002):
            for encoder in self.encoders.values():
                encoder.tick(time.monotonic())

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        for encoder in self.encoders.values():
            encoder.node.nmt.stop_heartbeat()
        self.network.disconnect()

    def __enter__(self) -> CiaBus:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def six_encoders(
    interface: str, channel: str, node_ids: Sequence[int], **shipped: object
) -> CiaBus:
    """Six encoders at ``node_ids`` with serial numbers 1000 + ID, shipped as ``shipped`` says."""
    return CiaBus(interface, channel, {n: Shipped(serial=1000 + n, **shipped) for n in node_ids})
