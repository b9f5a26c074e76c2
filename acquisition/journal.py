"""The session journal: everything an acquisition captured, rewritten atomically after each change.

A JSON document (format in ``docs/acquisition.md``) holding the settings, the profile, when the
session started and each run that added to it, every captured pose with its stillness figures,
the poses rejected (duplicates, outliers) and the fault events seen. It is replaced with
:func:`armcal.base.atomicfile.atomic_write_bytes` (temporary file, fsync, rename), so a crash at any
moment leaves the previous or the new journal, never a torn one: nothing already captured is
lost. A new run given an unfinished journal continues from it and says so; a finished one
(its capture completed) is never reused silently. What a run does with the journal is decided
once, before anything starts (:func:`plan_session`: resume, a new session, or the finished one
identified again), and carried out when the capture begins (:meth:`SessionPlan.open`): only then
is an old journal archived beside it, never deleted. A resume whose encoders' serial
numbers differ from the journal's is refused: another arm.
"""

from __future__ import annotations

import collections
import datetime
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.capture_events import CapturedPose, Rejection, Stillness
from armcal.base import inputlimits
from armcal.base.atomicfile import atomic_write_bytes
from armcal.base.clock import utc_now
from armcal.base.errors import ArmcalError, ConfigError, DataFileError
from armcal.base.inputfiles import read_input_text
from armcal.calib.posedata import READING_LIMIT_DEG, PoseData
from armcal.calib.posefile import write_poses
from armcal.calib.repeats import copies_message, exact_copies
from armcal.drivers.base import FaultEvent, same_encoders

FORMAT = "armcal-acquisition-journal"
FORMAT_VERSION = 1
#: Fault incidents kept in the journal (the most recent); ``fault_counts`` counts all of them.
MAX_FAULTS = 2000


@dataclass
class Journal:
    """An acquisition session; :meth:`save` writes it to ``path``."""

    path: Path
    settings: CaptureSettings
    profile_name: str
    started_utc: str
    runs: list[dict[str, Any]] = field(default_factory=list)
    poses: list[CapturedPose] = field(default_factory=list)
    rejections: list[Rejection] = field(default_factory=list)
    #: Poses the operator took back (undo), kept for the record; never identified.
    undone: list[CapturedPose] = field(default_factory=list)
    faults: list[FaultEvent] = field(default_factory=list)
    fault_counts: collections.Counter[str] = field(default_factory=collections.Counter)
    #: Incidents recorded by this process (numbers are unique only within one process).
    _incidents: set[int] = field(default_factory=set, init=False, repr=False, compare=False)
    #: Results of ``armcal verify`` runs on these poses (:mod:`armcal.acquisition.verification`).
    verifications: list[dict[str, Any]] = field(default_factory=list)
    #: When the capture completed (every seat full, or the guide's target reached); None: not.
    completed_utc: str | None = None

    @classmethod
    def create(cls, path: str | Path, settings: CaptureSettings, profile_name: str) -> Journal:
        return cls(Path(path), settings, profile_name, utc_now())

    @classmethod
    def open(
        cls, path: str | Path, settings: CaptureSettings, profile_name: str, source: str
    ) -> Journal:
        """Resume the unfinished journal at ``path`` if there is one, else start one; record
        this run (:func:`plan_session` with no option, carried out). Nothing is written until
        :meth:`save` (the runner saves once the source is open).

        :raises DataFileError: the existing file is not a valid journal.
        :raises ConfigError: it is finished (naming ``--new-session`` and ``--reidentify``),
            belongs to another arm, or holds seats this run does not name.
        """
        return plan_session(path, settings, profile_name).open(settings, profile_name, source)

    @property
    def resumed(self) -> bool:
        """This run continues a session that already had poses."""
        return bool(self.runs) and self.runs[-1].get("poses_before", 0) > 0

    def finished_for(self, settings: CaptureSettings) -> bool:
        """The capture completed, and a run with ``settings`` would add nothing to it (no new
        seat, no more poses per seat, no higher ``max_poses``): resuming it would silently
        identify the old poses again. Journals written before completion was recorded count
        as completed when every seat has its poses (with ``max_poses``: that many in all)."""
        counts = collections.Counter(p.seat for p in self.poses)
        completed = self.completed_utc is not None or (
            len(self.poses) >= self.settings.max_poses
            if self.settings.max_poses is not None
            else all(counts[seat] >= self.settings.poses_per_seat for seat in self.settings.seats)
        )
        more_poses = any(counts[seat] < settings.poses_per_seat for seat in settings.seats)
        more_in_all = settings.max_poses is not None and (
            self.settings.max_poses is None or settings.max_poses > self.settings.max_poses
        )
        return completed and not (more_poses or more_in_all)

    def summary(self) -> str:
        """``47 poses in A, B``."""
        seats = [seat for seat in self.settings.seats if any(p.seat == seat for p in self.poses)]
        return f"{len(self.poses)} poses in {', '.join(seats) or 'no seat'}"

    def session_message(self) -> str:
        """What this run does with the journal: resume it, or start a session."""
        if self.resumed:
            return f"resuming session of {self.started_utc}: {self.summary()}"
        return f"new session {self.started_utc}: journal {self.path}"

    def check_encoders(self, serials: Sequence[int | None]) -> None:
        """Refuse encoders whose serial numbers differ from those an earlier run of this
        session read (:meth:`encoder_serials`): another arm's.

        :raises ConfigError: naming both, and ``--new-session``.
        """
        known = self.encoder_serials()
        if known is not None and not same_encoders(known, serials):
            raise ConfigError(
                f"{self.path}: the session's encoders have serial numbers {list(known)}, "
                f"these {list(serials)}: another arm; pass --new-session to start its own "
                "session (this journal is archived, kept)"
            )

    def encoder_serials(self) -> tuple[int | None, ...] | None:
        """The encoder serials of the latest run that read them (None: no run did): the
        record of a calibration from this journal names the encoders."""
        for run in reversed(self.runs):
            found = run.get("encoder_serials")
            if found is not None:
                return tuple(found)
        return None

    def check_resumable(self, settings: CaptureSettings, profile_name: str) -> None:
        if profile_name != self.profile_name:
            raise ConfigError(
                f"{self.path}: a journal of arm {self.profile_name!r}, "
                f"this run is for {profile_name!r}"
            )
        missing = sorted({p.seat for p in self.poses} - set(settings.seats))
        if missing:
            raise ConfigError(
                f"{self.path}: the journal has poses in seat(s) {', '.join(missing)}, which "
                f"--seats {','.join(settings.seats)} does not name"
            )

    def add_pose(self, pose: CapturedPose) -> None:
        self.poses.append(pose)

    def undo_pose(self, pose: CapturedPose) -> None:
        """Move ``pose`` (the latest of its seat) from the poses to the undone record.

        :raises ConfigError: the journal does not hold it.
        """
        try:
            index = len(self.poses) - 1 - self.poses[::-1].index(pose)
        except ValueError:
            raise ConfigError(f"{self.path}: no such pose to undo") from None
        self.undone.append(self.poses.pop(index))

    @property
    def duplicates(self) -> tuple[Rejection, ...]:
        """The rejections of kind duplicate (read only: add with :meth:`add_rejection`)."""
        return tuple(r for r in self.rejections if r.kind == "duplicate")

    def add_rejection(self, rejection: Rejection) -> None:
        self.rejections.append(rejection)

    def add_fault(self, event: FaultEvent) -> bool:
        """Record a fault event; True when it is a new incident, counted now.

        A later event of an incident already here (its end, say) replaces the entry and is
        not counted again: ``fault_counts`` counts incidents.
        """
        if event.incident and event.incident in self._incidents:  # 0: no identity
            for i in reversed(range(len(self.faults))):
                if self.faults[i].incident == event.incident:
                    self.faults[i] = replace(event, start_s=self.faults[i].start_s)
                    break
            return False
        self._incidents.add(event.incident)
        self.fault_counts[event.kind] += 1
        self.faults.append(event)
        del self.faults[:-MAX_FAULTS]
        return True

    def save(self) -> None:
        """Replace the file atomically (no ``.bak``: the journal only grows; an undone pose
        moves to ``undone``)."""
        text = json.dumps(self.to_dict(), indent=1) + "\n"
        atomic_write_bytes(self.path, text.encode(), backup=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "profile": self.profile_name,
            "started_utc": self.started_utc,
            "saved_utc": utc_now(),
            "settings": self.settings.to_dict(),
            "runs": self.runs,
            "poses": [asdict(p) for p in self.poses],
            "rejections": [asdict(r) for r in self.rejections],
            "undone": [asdict(p) for p in self.undone],
            "fault_counts": dict(self.fault_counts),
            "faults": [asdict(f) for f in self.faults],
            "verifications": self.verifications,
            "completed_utc": self.completed_utc,
        }

    def pose_data(self) -> PoseData:
        """The captured poses for identification.

        :raises ConfigError: nothing captured yet.
        """
        if not self.poses:
            raise ConfigError(f"{self.path}: no poses captured yet")
        readings = np.array([p.readings_deg for p in self.poses])
        return PoseData(readings, np.array([p.seat for p in self.poses]))

    def export_poses(self, path: str | Path) -> None:
        """Write the captured poses as a pose file (CSV, :mod:`armcal.calib.posefile`)."""
        write_poses(path, self.pose_data())


def read_journal(path: str | Path) -> Journal:
    """Read and validate a journal.

    :raises DataFileError: missing, not JSON, another format or version, or a malformed entry
        (the message names the file and the entry).
    """
    path = Path(path)
    text = read_input_text(path, "journal")
    inputlimits.check_json(path, text)
    try:
        doc = json.loads(text, object_pairs_hook=_unique_keys)
    except _DuplicateKey as err:
        raise DataFileError(path, f"key {err} given twice in one object (a hand edit?)") from None
    except json.JSONDecodeError as err:
        raise DataFileError(path, f"not valid JSON: {err}", line=err.lineno) from err
    except RecursionError:
        raise inputlimits.too_deep(path) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise DataFileError(path, f'not an acquisition journal (no "format": "{FORMAT}")')
    version = doc.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or version != FORMAT_VERSION:
        raise DataFileError(
            path,
            f"format_version {doc.get('format_version')!r}; this armcal reads {FORMAT_VERSION}",
        )
    try:
        return _from_doc(path, doc)
    except DataFileError:
        raise
    except ArmcalError as err:
        raise DataFileError(path, str(err)) from err
    except (KeyError, TypeError, ValueError) as err:
        raise DataFileError(path, f"malformed journal: {err!r}") from err


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object, refused when a key repeats (``json`` keeps the last silently: a second
    ``"poses"`` list dropped the first)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(repr(key))
        out[key] = value
    return out


def _from_doc(path: Path, doc: Mapping[str, Any]) -> Journal:
    settings = CaptureSettings.from_dict(_get(doc, "settings", dict))
    journal = Journal(
        path,
        settings,
        _get(doc, "profile", str),
        _get(doc, "started_utc", str),
        runs=list(_get(doc, "runs", list)),
    )
    if not all(isinstance(run, dict) for run in journal.runs):
        raise ConfigError("runs: each run must be an object")
    for i, entry in enumerate(_get(doc, "poses", list), start=1):
        journal.poses.append(_pose(entry, f"pose {i}", settings.seats))
    copies = exact_copies([p.readings_deg for p in journal.poses], [p.seat for p in journal.poses])
    if copies:  # a capture never keeps two identical means: a hand edit
        names = [f"pose {i}" for i in range(1, len(journal.poses) + 1)]
        raise ConfigError(copies_message(copies, names))
    _check_counts(journal)
    for i, entry in enumerate(doc.get("undone", []), start=1):  # absent before undo existed
        journal.undone.append(_pose(entry, f"undone pose {i}", settings.seats))
    # journals written before outliers were rejected list only duplicates, under "duplicates"
    key = "duplicates" if "duplicates" in doc and "rejections" not in doc else "rejections"
    for i, entry in enumerate(_get(doc, key, list), start=1):
        journal.rejections.append(_rejection(entry, f"rejection {i}", settings.seats))
    journal.faults = [FaultEvent(**entry) for entry in _get(doc, "faults", list)]
    for kind, count in _get(doc, "fault_counts", dict).items():
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ConfigError(f"fault_counts {kind!r} must be a count (integer >= 0): {count!r}")
        journal.fault_counts[kind] = count
    if "verifications" in doc:  # journals written before armcal verify have none
        journal.verifications = list(_get(doc, "verifications", list))
    completed = doc.get("completed_utc")  # absent before completion was recorded
    if completed is not None and not _is_timestamp(completed):
        shown = repr(completed)[:40]
        raise ConfigError(f"completed_utc must be a timestamp like 2026-12-17T08:11:12Z: {shown}")
    journal.completed_utc = completed
    return journal


def _check_counts(journal: Journal) -> None:
    """No more poses than the settings capture: ``poses_per_seat`` in each seat, or with
    ``max_poses`` that many in all (a hand edit overfilled a seat)."""
    settings, counts = journal.settings, collections.Counter(p.seat for p in journal.poses)
    if settings.max_poses is not None:
        if len(journal.poses) > settings.max_poses:
            raise ConfigError(
                f"{len(journal.poses)} poses, more than the settings' max_poses "
                f"{settings.max_poses} (a hand edit?)"
            )
        return
    over = [f"{seat} ({n})" for seat, n in counts.items() if n > settings.poses_per_seat]
    if over:
        raise ConfigError(
            f"seat(s) {', '.join(over)} hold more poses than the settings' poses_per_seat "
            f"{settings.poses_per_seat} (a hand edit?)"
        )


def _is_timestamp(value: object) -> bool:
    """A UTC timestamp as :func:`armcal.base.clock.utc_now` writes it."""
    if not isinstance(value, str) or not value.endswith("Z"):
        return False
    try:
        datetime.datetime.fromisoformat(value[:-1])
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class SessionPlan:
    """What a run does with the session journal at ``path``, decided once, before anything
    starts (:func:`plan_session`), and carried out when the capture begins (:meth:`open`):

    - ``"resume"``: continue the unfinished session there (or start the first one);
    - ``"new"``: start a new session; the journal there (``found``) is archived beside it when
      the plan is carried out, not before;
    - ``"reidentify"``: identify the finished session ``found`` again; nothing is captured.
    """

    path: Path
    action: str
    #: The journal at ``path`` when the plan was made (None: there was none).
    found: Journal | None = None
    #: A verification's journal: a finished one names ``--new-session`` only.
    verification: bool = False
    #: The file ``found`` was read from (inode, mtime, size): the one a new session archives.
    found_file: tuple[int, int, int] | None = None

    def begin(self) -> SessionPlan:
        """Carry out what comes before the capture: a ``"new"`` plan archives the journal it
        found, if that is still the file at ``path`` (so carried out twice, it archives
        nothing more). Returns what is left to carry out: resume what is there now.

        :raises ConfigError: the old journal cannot be archived.
        """
        if self.action != "new":
            return self
        if self.found is not None and _file_of(self.path) == self.found_file:
            archive(self.found)
        return SessionPlan(self.path, "resume", verification=self.verification)

    def open(self, settings: CaptureSettings, profile_name: str, source: str) -> Journal:
        """Carry the plan out for a capture with ``settings`` from ``source``: :meth:`begin`
        (a new session's predecessor archived), then resume the journal at ``path`` or start
        one, and record this run.

        :raises DataFileError: the journal at ``path`` is not a valid journal.
        :raises ConfigError: a ``"reidentify"`` plan (it captures nothing); the journal there
            is finished, belongs to another arm or holds seats this run does not name; the old
            journal cannot be archived.
        """
        if self.action == "reidentify":
            raise ConfigError(f"{self.path}: --reidentify identifies the session again, no capture")
        self.begin()
        current = read_journal(self.path) if self.path.exists() else None
        if current is None:
            journal = Journal.create(self.path, settings, profile_name)
        else:
            _refuse_finished(current, settings, verification=self.verification)
            journal = current
            journal.check_resumable(settings, profile_name)
            journal.settings = settings
        journal.runs.append(
            {"started_utc": utc_now(), "source": source, "poses_before": len(journal.poses)}
        )
        return journal


def plan_session(
    path: str | Path,
    settings: CaptureSettings,
    profile_name: str,
    *,
    new_session: bool = False,
    reidentify: bool = False,
    verification: bool = False,
) -> SessionPlan:
    """Decide what a run with ``settings`` does with the journal at ``path`` (nothing is moved
    or written here): with ``new_session``, a new session; with ``reidentify``, the finished
    session identified again; otherwise the unfinished one resumed, or the first one started.
    A finished session is never reused silently.

    :raises DataFileError: the file is not a valid journal, or ``reidentify`` and none there.
    :raises ConfigError: it is finished and neither option is given (naming ``--new-session``
        and, but for a ``verification``, ``--reidentify``); both options; ``reidentify`` of an
        unfinished session or another arm's.
    """
    path = Path(path)
    if reidentify:
        if new_session:
            raise ConfigError("--reidentify identifies the session's poses again: no new session")
        return SessionPlan(path, "reidentify", _finished_session(path, profile_name))
    found = read_journal(path) if path.exists() else None
    if new_session:
        return SessionPlan(path, "new", found, verification, _file_of(path))
    if found is not None:
        _refuse_finished(found, settings, verification=verification)
    return SessionPlan(path, "resume", found, verification)


def _file_of(path: Path) -> tuple[int, int, int] | None:
    """Which file is at ``path`` (a journal is replaced, never rewritten in place)."""
    try:
        found = path.stat()
    except FileNotFoundError:
        return None
    return found.st_ino, found.st_mtime_ns, found.st_size


def _refuse_finished(journal: Journal, settings: CaptureSettings, *, verification: bool) -> None:
    """:raises ConfigError: ``journal`` is finished for a run with ``settings``."""
    if journal.finished_for(settings):
        hint = "" if verification else (
            " or, to calibrate, --reidentify to identify the same poses again"
        )
        raise ConfigError(
            f"{journal.path}: the session of {journal.started_utc} is finished "
            f"({journal.summary()}): pass --new-session to capture a new one (this journal is "
            f"archived beside it, with its date){hint}"
        )


def archive(journal: Journal) -> Path:
    """Move the journal aside, next to it, named by its session's start:
    ``params.journal.json`` -> ``params.journal.20261217T081112Z.json`` (``-2`` ... if taken).
    Never deleted, never written over.

    :raises ConfigError: it cannot be moved.
    """
    stamp = journal.started_utc.replace("-", "").replace(":", "")
    stem, suffix = journal.path.stem, journal.path.suffix
    for n in range(1, 1000):
        name = f"{stem}.{stamp}{'' if n == 1 else f'-{n}'}{suffix}"
        target = journal.path.with_name(name)
        if target.exists():
            continue
        try:
            os.link(journal.path, target)  # fails rather than replace one made meanwhile
            journal.path.unlink()
        except FileExistsError:
            continue
        except OSError as err:
            raise ConfigError(f"{journal.path}: cannot be archived as {target}: {err}") from err
        return target
    raise ConfigError(f"{journal.path}: 999 archived journals of that session exist")


def _finished_session(path: str | Path, profile_name: str) -> Journal:
    """The finished session at ``path``, to identify its poses again (nothing is captured).

    :raises DataFileError: no journal there, or not a valid one.
    :raises ConfigError: another arm's, or unfinished (resume it instead).
    """
    journal = read_journal(path)
    if journal.profile_name != profile_name:
        raise ConfigError(
            f"{journal.path}: a journal of arm {journal.profile_name!r}, "
            f"this run is for {profile_name!r}"
        )
    if not journal.finished_for(journal.settings):
        raise ConfigError(
            f"{journal.path}: the session of {journal.started_utc} is not finished "
            f"({journal.summary()}): resume it without --reidentify"
        )
    return journal


def _rejection(entry: Any, where: str, seats: Sequence[str]) -> Rejection:
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected an object")
    kind = entry.get("kind", "duplicate")
    if kind not in ("duplicate", "outlier"):
        raise ConfigError(f"{where}: kind {kind!r} is not duplicate or outlier")
    duplicate = kind == "duplicate"
    return Rejection(
        seat=_seat(entry, where, seats),
        timestamp_s=_number(entry, "timestamp_s", where),
        readings_deg=_readings(entry, where),
        distance_deg=_number(entry, "distance_deg", where) if duplicate else None,
        nearest=_count(entry, "nearest", where) if duplicate else None,
        kind=kind,
        reason=str(entry.get("reason", "")),
    )


def _pose(entry: Any, where: str, seats: Sequence[str]) -> CapturedPose:
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected an object")
    stillness = entry.get("stillness")
    if not isinstance(stillness, dict):
        raise ConfigError(f"{where}: missing its stillness figures")
    span = stillness.get("span_deg")
    if not isinstance(span, list) or len(span) != 6:
        raise ConfigError(f"{where}: stillness span_deg must be 6 numbers")
    poll = stillness.get("max_poll_s")
    return CapturedPose(
        seat=_seat(entry, where, seats),
        timestamp_s=_number(entry, "timestamp_s", where),
        readings_deg=_readings(entry, where),
        stillness=Stillness(
            window_s=_number(stillness, "window_s", where),
            samples=_count(stillness, "samples", where),
            span_deg=tuple(_number({"v": v}, "v", f"{where} span_deg") for v in span),
            max_poll_s=None if poll is None else _number(stillness, "max_poll_s", where),
        ),
    )


def _get(doc: Mapping[str, Any], key: str, kind: type) -> Any:
    if not isinstance(doc.get(key), kind):
        raise ConfigError(f"missing or malformed {key!r} (expected {kind.__name__})")
    return doc[key]


def _seat(entry: Mapping[str, Any], where: str, seats: Sequence[str]) -> str:
    seat = entry.get("seat")
    if seat not in seats:
        raise ConfigError(f"{where}: seat {seat!r} is not one of the settings' {list(seats)}")
    return str(seat)


#: Largest magnitude of a journal number: far beyond any reading, time or duration, and a float.
NUMBER_LIMIT = 1e15


def _number(entry: Mapping[str, Any], key: str, where: str) -> float:
    value: Any = entry.get(key)
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not number or abs(value) > NUMBER_LIMIT or not math.isfinite(value):
        shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:20]}... (too large)"
        raise ConfigError(f"{where}: {key} must be a finite number, got {shown}")
    return float(value)


def _count(entry: Mapping[str, Any], key: str, where: str) -> int:
    value = entry.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= NUMBER_LIMIT:
        shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:20]}... (too large)"
        raise ConfigError(f"{where}: {key} must be an integer >= 0, got {shown}")
    return value


def _readings(entry: Mapping[str, Any], where: str) -> tuple[float, ...]:
    values = entry.get("readings_deg")
    if not isinstance(values, list) or len(values) != 6:
        raise ConfigError(f"{where}: readings_deg must be 6 numbers (degrees)")
    readings = tuple(
        _number({f"readings_deg[{i}]": v}, f"readings_deg[{i}]", where)
        for i, v in enumerate(values)
    )
    if max(map(abs, readings)) > READING_LIMIT_DEG:
        raise ConfigError(
            f"{where}: readings_deg {list(readings)} beyond +-{READING_LIMIT_DEG:g} degrees, "
            "which no absolute encoder reports"
        )
    return readings
