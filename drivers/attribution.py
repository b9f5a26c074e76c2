"""Who is to blame for a SYNC window that is not a pose: an encoder, or the host.

:class:`~armcal.drivers.coherence.SyncAssembler` says which windows are whole; this says, for the
others, what happened, as one incident per fault and not one per SYNC: nodes falling silent,
answers late or twice, our own SYNC not seen back, and windows no encoder answered, which are a
late host when they are short and followed by answers again (six encoders do not stop and come
back at once).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from armcal.drivers.coherence import Window
from armcal.drivers.errors import DriverError, EncoderTimeoutError, FrameError, HostTimingError

#: Longest run of windows no encoder answered that is held as a late host (s between their
#: SYNCs); longer, the encoders are silent.
HOLD_MOST_S = 0.25

#: ``record(error, timestamp_s)``: how a fault is recorded (``EncoderSource.record_fault``).
Record = Callable[[DriverError, float], object]


class Attribution:
    """Judges each closed window of one bus: a pose to deliver, or a fault to record (once).

    Not thread-safe: the receive thread feeds it.
    """

    def __init__(self, node_ids: Sequence[int], record: Record) -> None:
        self.node_ids = tuple(node_ids)
        self._joint_of: Mapping[int, int] = {n: j + 1 for j, n in enumerate(self.node_ids)}
        self._record = record
        #: Windows judged but not delivered as poses, since this object was made.
        self.windows_lost = 0
        self.restart()

    def restart(self) -> None:
        """A fresh bus (opened or reopened): start-up windows are no faults again."""
        #: Nodes not answering now (expected to answer nothing).
        self.silent: set[int] = set()
        #: Nodes back since the last delivered pose (its status says RECOVERED).
        self.recovered: set[int] = set()
        #: Windows in a row no encoder answered, judged with the next (see _report_incoherent).
        self._held: list[Window] = []
        #: False until the first coherent window: start-up windows are not faults.
        self.settled = False

    def judge(self, window: Window) -> bool:
        """Record what ``window`` says; True when it is to be delivered as a pose."""
        if not window.coherent:
            if self.settled:
                self.windows_lost += 1
                self._report_incoherent(window)
            elif not self.silent or set(window.missing) != set(self.node_ids):
                self.silent = set(window.missing)  # the latest answers; none at all: a late host
            return False
        self.settled = True
        if self._held:
            held, self._held = self._held, []
            self._host_was_late(held)
        for node in [n for n in self.silent if n in window.counts]:
            self.silent.discard(node)
            self.recovered.add(node)
        if not window.trusted:  # a node in it may have answered the SYNC before
            self.windows_lost += 1
            return False
        return True

    def _report_incoherent(self, window: Window) -> None:
        """One event when nodes fall silent (not one per SYNC), one per window answered late.

        When no encoder answered a SYNC in its window and every one of them answered twice in
        the next (the answers came after the next SYNC), the host was late, not six encoders
        at once: that pair is one host-timing fault with no joint to blame. So a window with
        no answer at all is judged only with the next answered one: windows in a row for up to
        ``HOLD_MOST_S`` are a late host (or lost SYNCs), longer ones a silence. The encoders
        already silent are not expected to answer: while one is, a window none of the others
        answered is held too (a late host during a silence is no second silence).
        """
        held, self._held = self._held, []
        answering = self._answering()
        unanswered = bool(answering) and set(window.missing) >= answering
        unanswered = unanswered and not window.skipped_syncs
        if held:
            if unanswered and window.timestamp_s - held[0].timestamp_s <= HOLD_MOST_S:
                self._held = [*held, window]
                return
            if unanswered:
                self._report_silent(held[0])  # too long for a late host: silent
            elif set(window.duplicated) | set(window.late) >= answering:
                self._record(
                    HostTimingError(
                        f"every encoder's answer to {_syncs(held)} came after SYNC "
                        f"{window.counter}: the host was late (scheduling), not the encoders; "
                        f"{_dropped([*held, window])}"
                    ),
                    held[0].timestamp_s,
                )
                return
            else:
                self._host_was_late(held)
        elif unanswered:
            self._held = [window]
            return
        self._report_silent(window)
        doubled = sorted(window.duplicated | window.late)

        if doubled:
            self._record(
                FrameError(
                    f"{self.names(doubled)} answered SYNC {window.counter} late or twice; "
                    "pose dropped",
                    code="late",
                    **self.one(doubled),
                ),
                window.timestamp_s,
            )
        if window.skipped_syncs:
            self._record(
                HostTimingError(
                    f"{window.skipped_syncs} of our own SYNC(s) after counter {window.counter} "
                    "not seen back: the receiving side fell behind"
                ),
                window.timestamp_s,
            )

    def _host_was_late(self, held: Sequence[Window]) -> None:
        """Windows no encoder answered, for less than ``HOLD_MOST_S``, then answers again: the
        encoders do not all stop at once and come back; the host was late or SYNCs were lost."""
        self._record(
            HostTimingError(
                f"no encoder answered {_syncs(held)}, then they answered again: "
                f"{_were_lost(held)} or the host was late, not the encoders; {_dropped(held)}"
            ),
            held[0].timestamp_s,
        )

    def _answering(self) -> set[int]:
        """The nodes expected to answer a SYNC: those not known to be silent."""
        return set(self.node_ids) - self.silent

    def _report_silent(self, window: Window) -> None:
        newly_silent = [n for n in window.missing if n not in self.silent]
        self.silent.update(window.missing)
        if newly_silent:
            self._record(
                EncoderTimeoutError(
                    f"no answer to SYNC {window.counter} from {self.names(newly_silent)}",
                    **self.one(newly_silent),
                ),
                window.timestamp_s,
            )

    def names(self, nodes: Sequence[int]) -> str:
        return ", ".join(f"joint {self._joint_of[n]} (node {n})" for n in nodes)

    def one(self, nodes: Sequence[int]) -> dict[str, int]:
        """``joint`` and ``node`` for an error about exactly one encoder."""
        return {"joint": self._joint_of[nodes[0]], "node": nodes[0]} if len(nodes) == 1 else {}


def _syncs(held: Sequence[Window]) -> str:
    """ "SYNC 7", or "SYNCs 7 to 9" for a run of windows."""
    if len(held) == 1:
        return f"SYNC {held[0].counter}"
    return f"SYNCs {held[0].counter} to {held[-1].counter}"


def _dropped(windows: Sequence[Window]) -> str:
    return "pose dropped" if len(windows) == 1 else f"{len(windows)} poses dropped"


def _were_lost(held: Sequence[Window]) -> str:
    return "that SYNC was lost" if len(held) == 1 else "those SYNCs were lost"
