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

A coherent window is *trusted* (delivered as a pose) only when the window before it was coherent
too. Bus order cannot tell a node's answer to SYNC *k* that came after SYNC *k+1* (an answer held
up past the synchronous window, or one to a SYNC from before a reopen) from its answer to *k+1*:
the window such an answer lands in holds one frame per node and looks whole. But the window it
was missing from was not whole, so the window after any incomplete one, and the first window
after opening (or reopening) the bus, is never delivered: every node must first answer two SYNCs
in a row in step.

An optional ``sync_window_s`` also drops TPDOs that arrive later than that after their SYNC.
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
    #: The window before this one was coherent (every node answered it once, in step).
    follows_coherent: bool = False

    @property
    def coherent(self) -> bool:
        return not (self.missing or self.duplicated or self.late or self.bad or self.skipped_syncs)

    @property
    def trusted(self) -> bool:
        """Coherent, after a coherent window: no answer in it can belong to an earlier SYNC."""
        return self.coherent and self.follows_coherent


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
        #: The last closed window was coherent (False at the start: nothing is known yet).
        self._in_step = False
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
            closed.follows_coherent, self._in_step = self._in_step, closed.coherent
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

    def _skipped(self, previous: int | None, current: int | None) -> int:
        if previous is None or current is None or not self.counter_overflow:
            return 0
        return (current - previous - 1) % self.counter_overflow
