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

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import can

from armcal.drivers import canopen_codec as co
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
