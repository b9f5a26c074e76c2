"""Faults as a technician reads them: by incident and by joint (no Textual).

An incident (:class:`armcal.drivers.base.FaultEvent`, one ``incident`` number from its first
sighting to its end) is told in a few words: "J4 silent 6.1 s, recovered", "J2 bad frame, ongoing";
host-timing incidents blame no encoder and are summed: "host timing: 3 poses dropped".
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from armcal.drivers.base import LOST, FaultEvent

#: How each incident kind reads (the drivers' ``DriverError.kind``).
KIND_WORDS = {
    "silent": "silent",
    "late": "late",
    "frame": "bad frame",
    "crc": "CRC error",
    "alarm": "alarm",
    "bus": "bus error",
    "lost": "bus lost",
    "open": "encoders not opening",
    "closed": "source closed",
}
HOST_TIMING = "host-timing"
#: Kinds of the encoders' own: with no joint named, several encoders were at fault.
ENCODER_KINDS = {"silent", "late", "frame", "crc", "alarm"}
#: An incident shorter than this was a single sighting (one SYNC, one poll).
ONCE_S = 0.05


class Incidents:
    """The latest state of each incident seen, by incident number (newest last)."""

    #: Incidents kept (the journal keeps them all).
    KEEP = 200

    def __init__(self) -> None:
        self.by_number: dict[int, FaultEvent] = {}

    def update(self, events: Iterable[FaultEvent]) -> list[FaultEvent]:
        """Take in events (new incidents or later states of known ones); returns the new."""
        new = []
        for event in events:
            if event.incident not in self.by_number:
                new.append(event)
            self.by_number[event.incident] = event
        for number in list(self.by_number)[: -self.KEEP]:
            del self.by_number[number]
        return new

    def stalling(self, sample_s: float | None) -> list[FaultEvent]:
        """Incidents going on with no sample delivered since they began (the data stopped)."""
        return [
            e
            for e in self.by_number.values()
            if e.end_s is None and (sample_s is None or e.start_s > sample_s)
        ]


def describe(event: FaultEvent) -> str:
    """One incident in a few words: who, what, how long, and whether it is over."""
    who = ""
    if event.joint:
        who = f"J{event.joint} "
    elif event.kind in ENCODER_KINDS:
        who = "encoders "
    what = KIND_WORDS.get(event.kind, event.kind)
    if event.end_s is None:
        return f"{who}{what}, ongoing"
    lasted_s = event.end_s - event.start_s
    if event.kind == LOST:
        return f"bus back after {lasted_s:.1f} s"
    if lasted_s < ONCE_S:
        return f"{who}{what} once, recovered"
    return f"{who}{what} {lasted_s:.1f} s, recovered"


def incident_lines(
    incidents: Sequence[FaultEvent], most: int = 3, *, capturing: bool = True
) -> list[str]:
    """The latest ``most`` incidents that blame an encoder or the line (newest last), then,
    while ``capturing``, the host-timing incidents summed: each dropped a pose, and no encoder
    is to blame (with nothing captured, no pose was dropped)."""
    host = [e for e in incidents if e.kind == HOST_TIMING]
    others = [describe(e) for e in incidents if e.kind != HOST_TIMING][-most:]
    if host and capturing:
        n = len(host)
        others.append(f"host timing: {n} pose{'s' if n > 1 else ''} dropped")
    return others


def counts_text(counts: Mapping[str, int]) -> str:
    """ "3 incidents (silent 1, host-timing 2)"."""
    total = sum(counts.values())
    if not total:
        return "faults: none"
    kinds = ", ".join(f"{kind} {n}" for kind, n in sorted(counts.items()))
    noun = "incident" if total == 1 else "incidents"
    return f"faults: {total} {noun}" + (f" ({kinds})" if kinds else "")
