"""Commission CiA 406 encoders for armcal over SDO: TPDO1 = position on every SYNC, heartbeat,
stored, read back. The steps are CiA 301's (v4.2, 7.5.2.35/36) PDO reconfiguration sequence:

1. NMT pre-operational (some devices refuse PDO changes while operational);
2. invalidate TPDO1: 0x1800:1 = 0x80000180 + node (bit 31);
3. transmission type 0x1800:2 = 1 (every SYNC);
4. clear the mapping count 0x1A00:0 = 0 (entries may only change while it is 0);
5. map the position 0x1A00:1 = 0x60040020 (0x6004:00, 32 bits);
6. mapping count 0x1A00:0 = 1;
7. validate TPDO1: 0x1800:1 = 0x180 + node;
8. heartbeat producer 0x1017 = N ms;
9. store all parameters: 0x1010:1 = "save" (0x65766173);
10. read back 0x1800:1, 0x1800:2, 0x1A00:0, 0x1A00:1 and 0x1017.

All nodes go through the steps together, one SDO per node per step. A node that aborts a step
stops there and is named with that step and the abort's CiA 301 meaning; the others go on.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import can

from armcal.drivers import canopen_codec as co
from armcal.drivers.errors import DriverInitError
from armcal.drivers.scan import SdoRounds

#: Seconds the nodes get to go pre-operational after the NMT command.
NMT_SETTLE_S = 0.05
#: Storing to non-volatile memory can take a while (CiA 301 does not bound it).
STORE_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class Step:
    """One SDO write of the sequence."""

    what: str
    index: int
    subindex: int
    value: int
    size: int

    def request(self) -> tuple[int, int, bytes]:
        return self.index, self.subindex, self.value.to_bytes(self.size, "little")

    def describe(self) -> str:
        return (
            f"{self.what} (0x{self.index:04X}:{self.subindex} = 0x{self.value:0{2 * self.size}X})"
        )


def steps(node: int, heartbeat_ms: int) -> list[Step]:
    """The writes that commission ``node`` (after NMT pre-operational), in order."""
    cob_id = co.TPDO1_BASE + node
    return [
        Step("invalidate TPDO1", co.OD_TPDO1_COMM, 1, co.PDO_INVALID | cob_id, 4),
        Step("transmission type every SYNC", co.OD_TPDO1_COMM, 2, 1, 1),
        Step("clear the mapping count", co.OD_TPDO1_MAPPING, 0, 0, 1),
        Step("map the position 0x6004", co.OD_TPDO1_MAPPING, 1, co.POSITION_MAPPING, 4),
        Step("mapping count 1", co.OD_TPDO1_MAPPING, 0, 1, 1),
        Step("validate TPDO1", co.OD_TPDO1_COMM, 1, cob_id, 4),
        Step(f"heartbeat {heartbeat_ms} ms", co.OD_HEARTBEAT_TIME, 0, heartbeat_ms, 2),
        Step('store ("save")', co.OD_STORE, 1, co.STORE_SIGNATURE, 4),
    ]


def expected(node: int, heartbeat_ms: int) -> dict[tuple[int, int], int]:
    """What is read back after the store, and what it must be."""
    return {
        (co.OD_TPDO1_COMM, 1): co.TPDO1_BASE + node,
        (co.OD_TPDO1_COMM, 2): 1,
        (co.OD_TPDO1_MAPPING, 0): 1,
        (co.OD_TPDO1_MAPPING, 1): co.POSITION_MAPPING,
        (co.OD_HEARTBEAT_TIME, 0): heartbeat_ms,
    }


@dataclass
class NodeResult:
    """How commissioning one node went."""

    node: int
    #: Steps done, in order.
    done: list[str] = field(default_factory=list)
    #: The step the node refused or did not answer, and why (None: every step done).
    failed: str | None = None
    #: Read back after the store: (index, subindex) -> value (None: unreadable).
    read_back: dict[str, int | None] = field(default_factory=dict)
    #: Objects whose read-back value is not what was written.
    mismatched: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.failed is None and not self.mismatched

    def to_dict(self) -> dict[str, object]:
        return {
            "node": self.node,
            "ok": self.ok,
            "done": self.done,
            "failed": self.failed,
            "read_back": self.read_back,
            "mismatched": self.mismatched,
        }


def commission(
    bus: can.BusABC,
    node_ids: Sequence[int],
    *,
    heartbeat_ms: int = 1000,
    sdo_timeout_s: float = 0.5,
) -> list[NodeResult]:
    """Run the sequence on every node of ``node_ids`` at once; one result per node."""
    results = {n: NodeResult(n) for n in node_ids}
    rounds = SdoRounds(bus, sdo_timeout_s)
    for node in node_ids:
        cob_id, data = co.nmt(co.NMT_PRE_OPERATIONAL, node)
        bus.send(can.Message(arbitration_id=cob_id, data=data, is_extended_id=False))
    time.sleep(NMT_SETTLE_S)
    plans = {n: steps(n, heartbeat_ms) for n in node_ids}
    for k in range(len(plans[node_ids[0]])):
        going = [n for n in node_ids if results[n].failed is None]
        if not going:
            break
        storing = plans[going[0]][k].index == co.OD_STORE
        rounds.timeout_s = STORE_TIMEOUT_S if storing else sdo_timeout_s
        outcomes = rounds.round({n: plans[n][k].request() for n in going})
        for node in going:
            step, got = plans[node][k], outcomes[node]
            if not got:
                results[node].failed = f"{step.describe()}: no answer within {rounds.timeout_s} s"
            elif isinstance(got[0], co.SdoAbort):
                results[node].failed = f"{step.describe()}: {got[0]}"
            else:
                results[node].done.append(step.what)
    rounds.timeout_s = sdo_timeout_s
    for index, sub in expected(node_ids[0], heartbeat_ms):
        values = rounds.read({n: (index, sub) for n in node_ids})
        for node in node_ids:
            value = values[node][0] if values[node] else None
            name = f"0x{index:04X}:{sub}"
            results[node].read_back[name] = value
            if results[node].failed is None and value != expected(node, heartbeat_ms)[index, sub]:
                results[node].mismatched.append(name)
    return [results[n] for n in node_ids]


#: Seconds an LSS answer, and the boot-up after the new ID is taken, may take.
LSS_TIMEOUT_S = 0.5
BOOT_TIMEOUT_S = 2.0


def set_node_id(bus: can.BusABC, new_id: int) -> int:
    """Give the one device on the bus node-ID ``new_id`` by LSS (CiA 305), store it, and reset
    its communication so it takes it; returns its old node-ID (0xFF: it had none).

    :raises DriverInitError: no answer, two answers (LSS global services need one device alone on
        the bus), a refusal, or no boot-up as ``new_id`` afterwards.
    """
    _send(bus, *co.lss(co.LSS_SWITCH_STATE_GLOBAL, 1))
    try:
        old_id = _lss_ask(bus, co.LSS_INQUIRE_NODE_ID, 0, "inquire node-ID")
        for command, value, what in (
            (co.LSS_CONFIGURE_NODE_ID, new_id, f"configure node-ID {new_id}"),
            (co.LSS_STORE_CONFIGURATION, 0, "store configuration"),
        ):
            error = _lss_ask(bus, command, value, what)
            if error:
                meaning = co.LSS_ERRORS[command].get(error, "manufacturer specific")
                raise DriverInitError(f"the encoder refused {what}: error {error} ({meaning})")
    finally:
        _send(bus, *co.lss(co.LSS_SWITCH_STATE_GLOBAL, 0))
    if 1 <= old_id <= 127:
        _send(bus, *co.nmt(co.NMT_RESET_COMMUNICATION, old_id))
    deadline_s = time.monotonic() + BOOT_TIMEOUT_S
    while (left_s := deadline_s - time.monotonic()) > 0:
        msg = bus.recv(left_s)
        if msg is not None and msg.arbitration_id == co.HEARTBEAT_BASE + new_id:
            return old_id
    raise DriverInitError(f"node-ID {new_id} stored, but no boot-up as node {new_id} followed")


def _send(bus: can.BusABC, cob_id: int, data: bytes) -> None:
    bus.send(can.Message(arbitration_id=cob_id, data=data, is_extended_id=False))


def _lss_ask(bus: can.BusABC, command: int, value: int, what: str) -> int:
    """Send an LSS request; the one answer's second byte. Waits the whole timeout, so that a
    second device answering is seen."""
    _send(bus, *co.lss(command, value))
    answers = []
    deadline_s = time.monotonic() + LSS_TIMEOUT_S
    while (left_s := deadline_s - time.monotonic()) > 0:
        msg = bus.recv(left_s)
        if msg is not None and msg.arbitration_id == co.LSS_SLAVE_COB_ID:
            with contextlib.suppress(co.CodecError):
                answers.append(co.decode_lss_answer(bytes(msg.data), command))
    if not answers:
        raise DriverInitError(f"no LSS answer to {what}: is an LSS encoder on the bus?")
    if len(answers) > 1:
        raise DriverInitError(
            f"{len(answers)} devices answered {what}: leave one encoder alone on the bus"
        )
    return answers[0]
