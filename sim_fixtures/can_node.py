"""One simulated CiA 406 encoder node: its NMT state, its SDO server (0x6001 resolution, 0x650B
serial number), its heartbeat, and its TPDO1 answer to a SYNC with the faults set on it."""

from __future__ import annotations

import time
from collections.abc import Callable

from armcal.drivers import canopen_codec as co

#: ``(cob_id, data)``: one frame to send.
Frame = tuple[int, bytes]


class SimNode:
    """A node of :class:`armcal.sim_fixtures.can_encoders.SimCanEncoders`, which sets its faults
    (``silent``, and the next ``drop``, ``late`` and ``truncate`` TPDOs)."""

    def __init__(
        self,
        node_id: int,
        counts_per_rev: int,
        serial_number: int,
        send: Callable[[int, bytes], None],
    ) -> None:
        self.node_id = node_id
        self.counts_per_rev = counts_per_rev
        self.serial_number = serial_number
        self._send = send
        self.state = co.STATE_BOOTUP
        self.silent = False
        self.drop = 0
        self.late = 0
        self.truncate = 0
        self.next_heartbeat_s = 0.0

    def boot(self, heartbeat_period_s: float) -> None:
        """A reset: boot-up heartbeat, pre-operational until NMT start, TPDO faults gone."""
        self.state = co.STATE_BOOTUP
        self.drop = self.late = self.truncate = 0
        if not self.silent:
            self._send(*co.heartbeat(self.node_id, co.STATE_BOOTUP))
        self.state = co.STATE_PRE_OPERATIONAL
        self.next_heartbeat_s = time.monotonic() + heartbeat_period_s

    def on_nmt(self, command: int, heartbeat_period_s: float) -> None:
        if command == co.NMT_START:
            self.state = co.STATE_OPERATIONAL
        elif command == co.NMT_STOP:
            self.state = co.STATE_STOPPED
        elif command == co.NMT_PRE_OPERATIONAL:
            self.state = co.STATE_PRE_OPERATIONAL
        elif command in (co.NMT_RESET_NODE, co.NMT_RESET_COMMUNICATION):
            self.boot(heartbeat_period_s)

    def on_sdo(self, data: bytes) -> None:
        """An SDO request: expedited uploads of the two objects answered, the rest aborted."""
        if self.silent:
            return
        try:
            index, subindex = co.decode_sdo_upload_request(data)
        except co.CodecError:
            self._send(*co.sdo_abort(self.node_id, 0, 0, 0x05040001))
            return
        values = {co.OD_RESOLUTION: self.counts_per_rev, co.OD_SERIAL_NUMBER: self.serial_number}
        if index in values and subindex == 0:
            value = values[index].to_bytes(4, "little")
            self._send(*co.sdo_upload_response(self.node_id, index, subindex, value))
        else:
            self._send(*co.sdo_abort(self.node_id, index, subindex, 0x06020000))

    def beat(self, now_s: float, heartbeat_period_s: float) -> None:
        """The heartbeat, when due."""
        if now_s >= self.next_heartbeat_s:
            self.next_heartbeat_s = now_s + heartbeat_period_s
            if not self.silent:
                self._send(*co.heartbeat(self.node_id, self.state))

    def answer(self, counts: int, now: list[Frame], later: list[Frame]) -> None:
        """This node's TPDO1 for a SYNC, into ``now`` or, when it is to be late, ``later``;
        none when it is not operational, silent or to drop it."""
        if self.state != co.STATE_OPERATIONAL or self.silent:
            return
        cob_id, payload = co.position_tpdo(self.node_id, counts)
        if self.drop:
            self.drop -= 1
            return
        if self.truncate:
            self.truncate -= 1
            payload = payload[:3]
        if self.late:
            self.late -= 1
            later.append((cob_id, payload))
            return
        now.append((cob_id, payload))
