"""Which TPDO answered which SYNC: the rule that keeps two SYNCs out of one pose.

CiA 406 encoders latch their position when a SYNC arrives and send it in TPDO1, which carries no
SYNC counter. The assembler therefore relies on bus order: the appliance's own SYNC is received
back (``receive_own_messages`` / kernel loopback) in the same queue as the TPDOs, at its place on
the wire, so every TPDO received between SYNC *k* and SYNC *k+1* answers SYNC *k* (an encoder
latches at a SYNC and answers before the next one; CiA 301's synchronous window). A window is
closed, and judged, when the next SYNC is seen:

- coherent: exactly one TPDO from every node, no SYNC counter skipped;
- otherwise it is dropped whole, naming the nodes that were missing or answered twice (a second
  answer means one of them belonged to an earlier SYNC), and the SYNC counter gap if our own
  SYNC echo went missing.

A coherent window is *trusted* (delivered as a pose) only when no node in it is suspect: a node
that answered nothing in the window before, while others did. Bus order cannot tell a node's
answer to SYNC *k* that came after SYNC *k+1* (an answer held up past the synchronous window) from
its answer to *k+1*: the window it lands in holds one frame per node and looks whole, but the node
was missing from the window before. The first window after opening (or reopening) the bus, and the
one after our own SYNC went unseen, are never trusted: an answer in it may be to a SYNC from before.
A window no node answered at all (a late host) makes nobody suspect: the encoders do not answer
some of one SYNC after the next one and the rest in time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field


@dataclass
class Window:
    """The TPDOs collected after one SYNC; judged when the next SYNC closes it."""

    #: SYNC counter byte (1..overflow), or None when SYNC carries no counter.
    counter: int | None
    #: Bus timestamp of the SYNC (s).
    timestamp_s: float
    counts: dict[int, int] = field(default_factory=dict)
    duplicated: set[int] = field(default_factory=set)
    late: set[int] = field(default_factory=set)
    #: Nodes whose frame in this window did not decode.
    bad: set[int] = field(default_factory=set)
    #: SYNCs that went by unseen between this window and the one that closed it.
    skipped_syncs: int = 0
    missing: tuple[int, ...] = ()
    #: Nodes whose answer here may be to the SYNC before: missing from the window before.
    suspect: frozenset[int] = frozenset()

    @property
    def coherent(self) -> bool:
        return not (self.missing or self.duplicated or self.late or self.bad or self.skipped_syncs)

    @property
    def trusted(self) -> bool:
        """Coherent, and no answer in it can belong to an earlier SYNC."""
        return self.coherent and not self.suspect


class SyncAssembler:
    """Collects TPDO positions per SYNC window; not thread-safe (one receive thread feeds it)."""

    def __init__(
        self,
        node_ids: Sequence[int],
        *,
        counter_overflow: int | None = None,
        sync_window_s: float | None = None,
    ) -> None:
        self.node_ids = tuple(node_ids)
        self.counter_overflow = counter_overflow
        self.sync_window_s = sync_window_s
        self._window: Window | None = None
        #: Nodes suspect in the window now open (all of them at the start: nothing is known).
        self._suspect = frozenset(self.node_ids)
        #: TPDOs seen before the first SYNC (ignored: they answer a SYNC we did not see).
        self.stray_tpdos = 0

    def on_sync(self, counter: int | None, timestamp_s: float) -> Window | None:
        """Close the open window (returned, judged) and open one for this SYNC."""
        closed = self._window
        if closed is not None:
            closed.missing = tuple(
                n for n in self.node_ids if n not in closed.counts and n not in closed.bad
            )
            closed.skipped_syncs = self._skipped(closed.counter, counter)
            closed.suspect, self._suspect = self._suspect, self._suspect_after(closed)
        self._window = Window(counter, timestamp_s)
        return closed

    def on_tpdo(self, node: int, counts: int, timestamp_s: float) -> None:
        window = self._window
        if window is None:
            self.stray_tpdos += 1
            return
        if self.sync_window_s is not None and timestamp_s - window.timestamp_s > self.sync_window_s:
            window.late.add(node)
            return
        if node in window.counts:
            window.duplicated.add(node)
        window.counts[node] = counts

    def mark_bad(self, node: int) -> None:
        """A frame from ``node`` in this window failed to decode: the window cannot be coherent."""
        if self._window is not None:
            self._window.bad.add(node)

    def _suspect_after(self, closed: Window) -> frozenset[int]:
        """The nodes suspect in the window after ``closed``."""
        if closed.skipped_syncs:
            return frozenset(self.node_ids)  # SYNCs went by unseen: anything may be late
        if not (closed.counts or closed.bad):
            return frozenset()  # nobody answered: a late host, not some nodes late
        return frozenset(closed.missing)

    def _skipped(self, previous: int | None, current: int | None) -> int:
        if previous is None or current is None or not self.counter_overflow:
            return 0
        return (current - previous - 1) % self.counter_overflow
