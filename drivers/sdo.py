"""Expedited SDO uploads at connect: one 32-bit object of one node, its answer awaited."""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence

from armcal.drivers import canopen_codec as co
from armcal.drivers.errors import DriverInitError, EncoderTimeoutError


class SdoReader:
    """Reads objects (resolution, serial number) from the nodes, one request at a time per node.

    The receive thread hands every SDO answer to :meth:`on_answer`; :meth:`upload_u32` runs on
    the thread that opens the source and waits for it.
    """

    def __init__(
        self, send: Callable[[int, bytes], None], joint_of: Mapping[int, int], timeout_s: float
    ) -> None:
        self._send, self._joint_of, self.timeout_s = send, joint_of, timeout_s
        self._waiting: dict[int, tuple[threading.Event, list[bytes]]] = {}

    def on_answer(self, node: int, data: bytes) -> None:
        """An SDO answer from ``node`` (ignored when nobody asked it)."""
        waiting = self._waiting.get(node)
        if waiting is not None:
            waiting[1].append(data)
            waiting[0].set()

    def upload_u32(self, node: int, index: int, *, required: bool) -> int | None:
        """Object ``index`` (subindex 0) of ``node``; None when it is not ``required`` and the
        node does not answer or refuses.

        :raises EncoderTimeoutError: a required object's answer did not come in time.
        :raises DriverInitError: a required object was refused or its answer is malformed.
        """
        joint = self._joint_of[node]
        event, box = threading.Event(), list[bytes]()
        self._waiting[node] = (event, box)
        try:
            self._send(*co.sdo_upload_request(node, index))
            if not event.wait(self.timeout_s):
                if required:
                    raise EncoderTimeoutError(
                        f"joint {joint} (node {node}) did not answer the SDO "
                        f"read of 0x{index:04X} within {self.timeout_s} s",
                        joint=joint,
                        node=node,
                    )
                return None
            value = co.decode_sdo_upload_response(box[0], index, 0)
        except (co.SdoAbort, co.CodecError) as err:
            if required:
                raise DriverInitError(
                    f"joint {joint} (node {node}): reading 0x{index:04X}: {err}"
                ) from err
            return None
        finally:
            self._waiting.pop(node, None)
        return int.from_bytes(value, "little")

    def identify(
        self, node_ids: Sequence[int], counts_per_rev: Sequence[int], *, configured: bool
    ) -> tuple[list[int], tuple[int | None, ...]]:
        """Resolution (0x6001) and serial number (0x650B) of every node: the counts per
        revolution (read, or ``counts_per_rev`` checked against them when ``configured``) and
        the serial numbers (None where a node refused).

        :raises DriverInitError: a node's resolution differs from the configured one.
        """
        cpr = list(counts_per_rev)
        serials: list[int | None] = []
        for joint, node in enumerate(node_ids, start=1):
            resolution = self.upload_u32(node, co.OD_RESOLUTION, required=not configured)
            if resolution is not None and configured and resolution != cpr[joint - 1]:
                raise DriverInitError(
                    f"joint {joint} (node {node}) reports {resolution} counts/rev, "
                    f"configured {cpr[joint - 1]}"
                )
            if resolution is not None:
                cpr[joint - 1] = resolution
            serials.append(self.upload_u32(node, co.OD_SERIAL_NUMBER, required=False))
        return cpr, tuple(serials)
