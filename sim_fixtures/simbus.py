"""A CAN bus between processes on one host, for the simulated encoders where there is no vcan.

python-can's ``virtual`` bus lives inside one process, and ``udp_multicast`` cannot echo a
sender's own frames (``receive_own_messages`` raises), needs msgpack, and sends on the
default-route network interface (TTL 1: the whole LAN segment, with one fixed port for everyone).
The driver needs the echo: its SYNC attribution reads its own SYNC back at its place among the
encoders' answers. So this bus is a hub on a Unix socket (``SOCK_SEQPACKET``, one frame per
packet, this host only): :class:`SimBusHub` relays every frame, in the order it arrived, to every
connected :class:`SimBus`, the sender included (kept only with ``receive_own_messages``), with
one timestamp, as a real bus would. python-can finds it as interface ``armcal_sim`` (entry point
in ``pyproject.toml``); the channel is the socket's path.

:meth:`SimBusHub.pull` plays a pulled USB adapter: every connection is closed and nobody can
connect for a while, and a connection's next receive fails with ENODEV and its sends with ENXIO,
as SocketCAN's do when the interface is deleted; the hosted nodes keep running.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import selectors
import socket
import struct
import threading
import time
from typing import Any

import can

#: arbitration id, flags (extended, error frame, remote, own), dlc, 8 data bytes, timestamp.
_FRAME = struct.Struct("<IBB8sd")
_EXTENDED, _ERROR, _REMOTE, _OWN = 1, 2, 4, 8


#: A connection whose hub closed it fails so: reported as SocketCAN's deleted interface (ENXIO).
_GONE = {errno.EPIPE, errno.ECONNRESET, errno.ENOTCONN, errno.ECONNREFUSED}


def _pack(msg: can.Message, timestamp_s: float = 0.0, flags: int = 0) -> bytes:
    flags |= (
        (_EXTENDED if msg.is_extended_id else 0)
        | (_ERROR if msg.is_error_frame else 0)
        | (_REMOTE if msg.is_remote_frame else 0)
    )
    return _FRAME.pack(msg.arbitration_id, flags, msg.dlc, bytes(msg.data), timestamp_s)


class SimBusHub:
    """The bus itself: accepts :class:`SimBus` connections on ``path`` and relays frames.

    One thread, started by :meth:`start`; :meth:`stop` closes every connection (the clients'
    next ``recv`` raises ``CanOperationError``) and removes the socket file.

    :param nodes: simulated nodes hosted on the hub's own thread (anything with
        ``start_on(port)`` and ``feed(message, now_s)``, such as
        :class:`armcal.sim_fixtures.can_encoders.SimCanEncoders`): they see every frame the moment
        it is relayed and answer in the same thread, with no hand-over between threads or
        processes in between, as encoders on a wire would.
    """

    #: Seconds between two ``feed`` calls to the hosted nodes when the bus is quiet.
    POLL_S = 0.02

    def __init__(self, path: str, nodes: Any = None) -> None:
        self.path = path
        self._nodes = nodes
        self._send_lock = threading.Lock()
        self._listener: socket.socket | None = None
        self._clients: list[socket.socket] = []
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        #: Frames relayed since start.
        self.frames = 0
        #: A pull asked for, for this many seconds; when connecting is possible again.
        self._pull_s: float | None = None
        self._pulled_until_s = 0.0

    def pull(self, duration_s: float) -> None:
        """The adapters are pulled for ``duration_s``: connections closed, none accepted.
        Called on the hub's thread (a hosted node's fault step)."""
        self._pull_s = duration_s

    def _listen(self) -> socket.socket:
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
        listener.bind(self.path)
        listener.listen(8)
        return listener

    def start(self) -> SimBusHub:
        self._listener = self._listen()
        if self._nodes is not None:
            self._nodes.start_on(_HubPort(self))
        self._thread = threading.Thread(target=self._run, name="armcal-simbus", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is not None:
            self._wake_w.send(b"x")
            self._thread.join()
            self._thread = None
        for sock in [*self._clients, self._listener]:
            if sock is not None:
                sock.close()
        self._clients, self._listener = [], None
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)

    def __enter__(self) -> SimBusHub:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def _run(self) -> None:
        assert self._listener is not None
        with selectors.DefaultSelector() as selector:
            selector.register(self._listener, selectors.EVENT_READ)
            selector.register(self._wake_r, selectors.EVENT_READ)
            while True:
                self._pull_or_plug(selector)
                events = selector.select(self.POLL_S)
                if self._nodes is not None and not events:
                    self._nodes.feed(None, time.monotonic())
                for key, _ in events:
                    sock = key.fileobj
                    if sock is self._wake_r:
                        return
                    if sock is self._listener:
                        client, _ = self._listener.accept()
                        self._clients.append(client)
                        selector.register(client, selectors.EVENT_READ)
                        continue
                    assert isinstance(sock, socket.socket)
                    packet = _recv_or_empty(sock)
                    if not packet:
                        selector.unregister(sock)
                        self._clients.remove(sock)
                        sock.close()
                        continue
                    self._relay(sock, packet)

    def _pull_or_plug(self, selector: selectors.BaseSelector) -> None:
        if self._pull_s is not None:
            self._pulled_until_s = time.monotonic() + self._pull_s
            self._pull_s = None
            for sock in [*self._clients, self._listener]:
                if sock is not None:
                    selector.unregister(sock)
                    sock.close()
            self._clients, self._listener = [], None
        elif self._listener is None and time.monotonic() >= self._pulled_until_s:
            self._listener = self._listen()
            selector.register(self._listener, selectors.EVENT_READ)

    def _relay(self, sender: socket.socket | None, packet: bytes) -> None:
        """To every client in arrival order, stamped now, the sender's copy marked as its own;
        then to the hosted nodes (unless they sent it)."""
        can_id, flags, dlc, data, _ = _FRAME.unpack(packet)
        stamp_s = time.time()
        with self._send_lock:
            for client in list(self._clients):
                own = _OWN if client is sender else 0
                with contextlib.suppress(OSError):  # a client gone: its own read notices
                    client.send(_FRAME.pack(can_id, flags | own, dlc, data, stamp_s))
            self.frames += 1
        if self._nodes is not None and sender is not None:
            self._nodes.feed(_unpack(packet, stamp_s), time.monotonic())


class _HubPort:
    """What hosted nodes send through: straight onto the hub's connections."""

    def __init__(self, hub: SimBusHub) -> None:
        self._hub = hub
        self.pull = hub.pull

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._hub._relay(None, _pack(msg))

    def shutdown(self) -> None:
        """Nothing to release: the hub owns the connections."""


def _unpack(packet: bytes, stamp_s: float) -> can.Message:
    can_id, flags, dlc, data, _ = _FRAME.unpack(packet)
    return can.Message(
        timestamp=stamp_s,
        arbitration_id=can_id,
        is_extended_id=bool(flags & _EXTENDED),
        is_error_frame=bool(flags & _ERROR),
        is_remote_frame=bool(flags & _REMOTE),
        dlc=dlc,
        data=data[:dlc],
        is_rx=not flags & _OWN,
    )


def _recv_or_empty(sock: socket.socket) -> bytes:
    try:
        return sock.recv(_FRAME.size)
    except OSError:
        return b""


class SimBus(can.BusABC):
    """One connection to a :class:`SimBusHub`: python-can interface ``armcal_sim``.

    :param channel: path of the hub's socket.
    :param receive_own_messages: also receive the frames this bus sent (the hub's echo).
    """

    def __init__(
        self,
        channel: str,
        *,
        receive_own_messages: bool = False,
        can_filters: Any = None,
        **kwargs: Any,
    ) -> None:
        self.channel_info = f"armcal-sim hub at {channel}"
        self._receive_own = receive_own_messages
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._sock.connect(channel)
        except OSError as err:
            self._sock.close()
            raise can.CanInitializationError(f"no simulated bus at {channel}: {err}") from err
        self._send_sock = self._sock.dup()
        self._channel = channel
        super().__init__(channel, can_filters=can_filters, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Waits up to ``timeout`` (None: as long as it takes) while the hub is behind.

        Sent through a second handle of the connection, never blocking by itself: the socket
        object's timeout is the receiving thread's (set per ``recv``, often a few ms), and a send
        under it failed with "timed out" as soon as a loaded hub left the queue a quarter full.
        """
        packet = _pack(msg)
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                self._send_sock.send(packet, socket.MSG_DONTWAIT)
                return
            except BlockingIOError:
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    raise can.CanOperationError(
                        f"simulated bus at {self._channel}: not taken within {timeout} s"
                    ) from None
                select.select([], [self._send_sock], [], remaining)
            except OSError as err:
                code = errno.ENXIO if err.errno in _GONE else err.errno
                raise can.CanOperationError(
                    f"simulated bus at {self._channel}: {err}", code
                ) from err

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            self._sock.settimeout(remaining)
            try:
                packet = self._sock.recv(_FRAME.size)
            except (TimeoutError, BlockingIOError):
                return None, False
            except OSError as err:
                raise can.CanOperationError(f"simulated bus at {self._channel}: {err}") from err
            if not packet:
                raise can.CanOperationError(
                    f"the simulated bus at {self._channel} went away", errno.ENODEV
                )
            message = _unpack(packet, _FRAME.unpack(packet)[4])
            if not message.is_rx and not self._receive_own:
                continue
            message.channel = self._channel
            return message, False

    def shutdown(self) -> None:
        super().shutdown()
        self._sock.close()
        self._send_sock.close()
