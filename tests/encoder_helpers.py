"""Helpers for the encoder tests: a leak check, a stand-in motion, short named timeouts."""

from __future__ import annotations

import copy
import errno
import itertools
import os
import signal
import threading
import time
from typing import TYPE_CHECKING, ClassVar

import can
import numpy as np
import pytest
from can.interfaces import virtual

if TYPE_CHECKING:
    from armcal.sim_fixtures.can_encoders import SimCanEncoders

#: Seconds a test waits for something that should happen at once on the virtual bus.
TIMEOUT_S = 2.0
#: Seconds a test waits to see that something does *not* come.
SHORT_TIMEOUT_S = 0.3
#: Seconds a leaked thread gets to finish before the test fails.
THREAD_GRACE_S = 2.0

_channel_ids = itertools.count()


def ctrl_c_as_in_a_terminal() -> None:
    """``preexec_fn`` giving a child SIGINT's default action: a shell running the tests in the
    background ignores SIGINT, and a Python started so never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def fresh_channel() -> str:
    """A virtual channel name no other test uses."""
    return f"armcal-test-{next(_channel_ids)}"


def ramp_motion(t_s: float) -> np.ndarray:
    """Six joints moving together at 20 deg/s, joint j offset by 10*j deg: in a coherent pose,
    ``angle[j] - 10*j`` is the same for every joint, so a mixed pose shows."""
    return 20.0 * t_s + 10.0 * np.arange(6) - 150.0


def assert_coherent_ramp(angles_deg: np.ndarray, tolerance_deg: float = 0.01) -> None:
    common = (np.asarray(angles_deg) - 10.0 * np.arange(6) + 180.0) % 360.0
    spread = np.ptp(common)
    assert min(spread, 360 - spread) < tolerance_deg, angles_deg


@pytest.fixture(autouse=True)
def no_leaks():
    """Fail a test that leaves a python-can virtual channel or a thread behind."""
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + THREAD_GRACE_S
    for thread in set(threading.enumerate()) - before:
        thread.join(max(deadline - time.monotonic(), 0))
    leaked = [t.name for t in set(threading.enumerate()) - before if t.is_alive()]
    assert not leaked, f"threads left running: {leaked}"
    with virtual.channels_lock:
        assert not virtual.channels, f"virtual channels left open: {list(virtual.channels)}"


class WiredBus(virtual.VirtualBus):
    """python-can's virtual bus with simulated nodes on the wire: every frame sent is handed to
    the nodes of its channel (``NODES``, run by :meth:`SimCanEncoders.start_on`) before ``send``
    returns, so they answer a SYNC in its window, as encoders in hardware do, however late a
    loaded host would have run a thread of theirs. Their timers run at each frame sent."""

    #: channel -> the nodes on its wire.
    NODES: ClassVar[dict[str, SimCanEncoders]] = {}

    def __init__(self, channel: str, **kwargs: object) -> None:
        super().__init__(channel=channel, preserve_timestamps=True, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        stamped = copy.copy(msg)
        stamped.timestamp = time.time()  # the nodes see the frame the receivers see
        super().send(stamped, timeout)
        nodes = self.NODES.get(self.channel_id)
        if nodes is not None:
            nodes.feed(stamped, time.monotonic())


class PullableBus(WiredBus):
    """A :class:`WiredBus` with an adapter that can be pulled, as SocketCAN behaves when
    the interface is deleted (``errno.ENODEV``) or taken down (``errno.ENETDOWN``): while
    ``PULLED[channel]`` holds an errno, opening fails with it, a receive fails with it once and
    then hears nothing, and a send fails (ENXIO for a deleted interface)."""

    #: channel -> the errno its adapter fails with, while pulled.
    PULLED: ClassVar[dict[str, int]] = {}

    def __init__(self, channel: str, **kwargs: object) -> None:
        code = self.PULLED.get(channel)
        if code is not None:
            raise OSError(code, os.strerror(code))
        super().__init__(channel=channel, **kwargs)
        self._pullable_channel = channel
        self._told = False

    def _pulled(self) -> int | None:
        return self.PULLED.get(self._pullable_channel)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        code = self._pulled()
        if code is None:
            return super()._recv_internal(timeout)
        if not self._told:
            self._told = True
            raise can.CanOperationError(f"Failed to receive: {os.strerror(code)}", code)
        super()._recv_internal(timeout)  # what the nodes send is lost
        return None, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        code = self._pulled()
        if code is not None:
            code = errno.ENXIO if code == errno.ENODEV else code
            raise can.CanOperationError(f"Failed to transmit: {os.strerror(code)}", code)
        super().send(msg, timeout)


def use_interface(monkeypatch: pytest.MonkeyPatch, name: str, bus: type[can.BusABC]) -> None:
    """``interface=name`` opens a ``bus``, for this test."""
    monkeypatch.setitem(can.interfaces.BACKENDS, name, (__name__, bus.__name__))
    monkeypatch.setattr(can.util, "VALID_INTERFACES", can.util.VALID_INTERFACES | {name})


@pytest.fixture
def pullable_interface(monkeypatch):
    """``interface="pullable"`` opens a :class:`PullableBus`."""
    use_interface(monkeypatch, "pullable", PullableBus)
    yield "pullable"
    PullableBus.PULLED.clear()
