"""The simulated encoders' bus between processes (sim_fixtures/simbus.py)."""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import can
import pytest

from armcal.sim_fixtures.simbus import SimBus, SimBusHub


def test_every_frame_reaches_every_client_and_the_sender_only_its_own_echo(tmp_path):
    path = str(tmp_path / "bus.sock")
    with SimBusHub(path):
        sender = SimBus(path, receive_own_messages=True)
        listener = SimBus(path)
        try:
            sender.send(can.Message(arbitration_id=0x80, data=b"\x07", is_extended_id=False))
            own, heard = sender.recv(1.0), listener.recv(1.0)
            assert own is not None and heard is not None
            assert (own.arbitration_id, own.is_rx) == (0x80, False)
            assert (heard.arbitration_id, bytes(heard.data), heard.is_rx) == (0x80, b"\x07", True)
            assert own.timestamp == heard.timestamp
        finally:
            sender.shutdown()
            listener.shutdown()


def test_send_waits_for_a_hub_that_is_behind_whatever_the_receiving_thread_polls_with(tmp_path):
    """A SYNC sender and a receiving thread share one connection: the receiver's short polls
    must not turn the sender's wait for a loaded hub into 'timed out'."""
    path = str(tmp_path / "bus.sock")
    hub = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)  # a hub that stalls for 0.5 s
    hub.bind(path)
    hub.listen(1)
    bus = SimBus(path)
    peer, _ = hub.accept()
    stop = threading.Event()
    received = 0

    def drain_later() -> None:
        nonlocal received
        time.sleep(0.5)
        peer.settimeout(0.5)
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                received += bool(peer.recv(64))

    def poll() -> None:
        while not stop.is_set():
            bus.recv(0.002)

    threads = [threading.Thread(target=drain_later), threading.Thread(target=poll)]
    for thread in threads:
        thread.start()
    frames = 2000  # far more than the socket buffer holds while the hub is stalled
    try:
        for counter in range(frames):
            message = can.Message(arbitration_id=0x80, data=[counter % 256], is_extended_id=False)
            bus.send(message, timeout=5.0)
        deadline = time.monotonic() + 5.0
        while received < frames and time.monotonic() < deadline:
            time.sleep(0.01)
        assert received == frames
    finally:
        stop.set()
        for thread in threads:
            thread.join()
        bus.shutdown()
        peer.close()
        hub.close()


def test_send_gives_up_after_its_timeout_when_the_hub_never_reads(tmp_path):
    path = str(tmp_path / "bus.sock")
    hub = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    hub.bind(path)
    hub.listen(1)
    bus = SimBus(path)
    peer, _ = hub.accept()
    message = can.Message(arbitration_id=0x80, data=[0], is_extended_id=False)
    try:
        with pytest.raises(can.CanOperationError, match=r"not taken within 0\.2 s"):
            for _ in range(100_000):
                bus.send(message, timeout=0.2)
    finally:
        bus.shutdown()
        peer.close()
        hub.close()
