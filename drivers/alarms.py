"""The nodes' alarms (CiA 301 EMCY): which encoder reports an error, until it says it is gone."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from armcal.drivers import canopen_codec as co
from armcal.drivers.errors import DriverError, EncoderFaultError, FrameError


class AlarmBook:
    """The alarms in force, by node. While any is, samples are withheld (a position from an
    encoder in alarm is not trusted) and a read raises the alarm's :class:`EncoderFaultError`.

    :param record: records each new alarm (``EncoderSource.record_fault``).
    """

    def __init__(self, joint_of: Mapping[int, int], record: Callable[[DriverError], object]):
        self._joint_of, self._record = joint_of, record
        self._alarms: dict[int, co.Emcy] = {}

    def __bool__(self) -> bool:
        return bool(self._alarms)

    def on_emcy(self, node: int, data: bytes) -> bool:
        """An EMCY from ``node``; True when it ended the node's alarm (EMCY 0x0000).

        :raises FrameError: the frame does not decode.
        """
        joint = self._joint_of[node]
        try:
            emcy = co.decode_emcy(data)
        except co.CodecError as err:
            raise FrameError(
                f"joint {joint} (node {node}): {err}", code="length", joint=joint, node=node
            ) from err
        if emcy.is_reset:
            return self._alarms.pop(node, None) is not None
        self._alarms[node] = emcy
        self._record(self._error(node, emcy))
        return False

    def reset(self) -> None:
        """The source opened afresh: no alarm is known."""
        self._alarms.clear()

    def clear(self, node: int) -> None:
        """The node rebooted: its errors are gone."""
        self._alarms.pop(node, None)

    def first(self) -> EncoderFaultError:
        """The error of the first alarm in force (call only while one is)."""
        node, emcy = next(iter(self._alarms.items()))
        return self._error(node, emcy)

    def _error(self, node: int, emcy: co.Emcy) -> EncoderFaultError:
        joint = self._joint_of[node]
        return EncoderFaultError(
            f"joint {joint} (node {node}): {emcy.describe()}",
            joint=joint,
            node=node,
            error_code=emcy.error_code,
        )
