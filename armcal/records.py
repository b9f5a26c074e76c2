"""The calibration records: every completed calibration and verification in a local SQLite file.

One row per job: the arm's identity (profile name and, where the drivers read them, the six
encoder serial numbers), the parameter vector and its standard deviations, the figures, the pose
data (so two records can be compared on each other's poses), the files written and the
journal's hash. The schema's version is ``PRAGMA user_version``; :data:`MIGRATIONS` brings an
older file up to date, inside a transaction. Writes are single transactions in WAL mode with
``synchronous=FULL``, so a process killed mid-write leaves the file as it was before that
write; a busy timeout lets two processes record at once.

Where: ``--db PATH``, else ``$ARMCAL_DB``, else ``$XDG_DATA_HOME/armcal/records.sqlite``
(``~/.local/share/armcal/records.sqlite``).
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from contextlib import closing, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armcal.base.clock import utc_now
from armcal.base.errors import ConfigError
from armcal.calib.posedata import PoseData

ENV_VAR = "ARMCAL_DB"
#: Seconds a writer waits for another process's transaction before giving up.
BUSY_TIMEOUT_S = 30.0

#: Schema migrations: entry i brings ``user_version`` i to i + 1.
MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE records (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        kind TEXT NOT NULL CHECK (kind IN ('calibration', 'verification')),
        recorded_utc TEXT NOT NULL,
        arm TEXT NOT NULL,
        encoder_serials TEXT,
        operator TEXT,
        software_version TEXT NOT NULL,
        data_sha256 TEXT NOT NULL,
        journal_sha256 TEXT,
        parameters TEXT NOT NULL,
        std TEXT NOT NULL,
        held TEXT NOT NULL,
        objective_mm REAL NOT NULL,
        figures TEXT NOT NULL,
        files TEXT NOT NULL,
        verdict TEXT NOT NULL
    );
    """,
    """
    ALTER TABLE records ADD COLUMN poses TEXT;
    CREATE INDEX records_by_arm ON records (arm, id);
    """,
)
SCHEMA_VERSION = len(MIGRATIONS)


def default_path(environ: Mapping[str, str] = os.environ) -> Path:
    """``$ARMCAL_DB``, else the user's data directory."""
    if environ.get(ENV_VAR):
        return Path(environ[ENV_VAR])
    data_home = environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(data_home) / "armcal" / "records.sqlite"


@dataclass(frozen=True)
class Record:
    """One recorded calibration or verification."""

    kind: str
    arm: str
    parameters: np.ndarray
    #: 1-sigma std of each identified parameter (held ones absent).
    std: dict[str, float]
    held: list[str]
    #: F of these parameters on this job's poses (mm).
    objective_mm: float
    data_sha256: str
    verdict: str
    software_version: str
    encoder_serials: tuple[int | None, ...] | None = None
    operator: str | None = None
    journal_sha256: str | None = None
    figures: dict[str, Any] = field(default_factory=dict)
    files: dict[str, Any] = field(default_factory=dict)
    #: The pose data, so records can be compared on each other's poses (None: not kept).
    poses: PoseData | None = None
    id: int | None = None
    recorded_utc: str = ""

    def identity(self) -> str:
        """The arm's name and, when known, its serial numbers: ``table1 [11, 12, ...]``."""
        if self.encoder_serials is None:
            return self.arm
        return f"{self.arm} {list(self.encoder_serials)}"


_COLUMNS = (
    "kind", "recorded_utc", "arm", "encoder_serials", "operator", "software_version",
    "data_sha256", "journal_sha256", "parameters", "std", "held", "objective_mm", "figures",
    "files", "verdict", "poses",
)  # fmt: skip


def _row(record: Record, recorded_utc: str) -> tuple[Any, ...]:
    poses = None
    if record.poses is not None:
        readings, seats = record.poses.readings_deg.tolist(), record.poses.seats.tolist()
        poses = json.dumps({"readings_deg": readings, "seat": seats})
    return (
        record.kind,
        recorded_utc,
        record.arm,
        None if record.encoder_serials is None else json.dumps(list(record.encoder_serials)),
        record.operator,
        record.software_version,
        record.data_sha256,
        record.journal_sha256,
        json.dumps([float(v) for v in record.parameters]),
        json.dumps(record.std),
        json.dumps(record.held),
        float(record.objective_mm),
        json.dumps(record.figures),
        json.dumps(record.files),
        record.verdict,
        poses,
    )


def _record(row: sqlite3.Row) -> Record:
    serials = row["encoder_serials"]
    poses = row["poses"]
    pose_data = None
    if poses is not None:
        doc = json.loads(poses)
        pose_data = PoseData(np.array(doc["readings_deg"]), np.array(doc["seat"]))
    return Record(
        kind=row["kind"],
        arm=row["arm"],
        parameters=np.array(json.loads(row["parameters"]), dtype=float),
        std=json.loads(row["std"]),
        held=json.loads(row["held"]),
        objective_mm=row["objective_mm"],
        data_sha256=row["data_sha256"],
        verdict=row["verdict"],
        software_version=row["software_version"],
        encoder_serials=None if serials is None else tuple(json.loads(serials)),
        operator=row["operator"],
        journal_sha256=row["journal_sha256"],
        figures=json.loads(row["figures"]),
        files=json.loads(row["files"]),
        poses=pose_data,
        id=row["id"],
        recorded_utc=row["recorded_utc"],
    )


class Records:
    """The records file; use as a context manager, or call :meth:`close`."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else default_path()
        if (path is not None or "ARMCAL_DB" in os.environ) and not self.path.parent.is_dir():
            # as for --out: a folder the user named and that is not there is a typo, not a
            # folder to make (only the default one, under the user's data folder, is made)
            raise ConfigError(
                f"records database {self.path}: the folder {self.path.parent} does not exist"
            )
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        except (OSError, sqlite3.Error) as err:
            raise ConfigError(f"records database {self.path}: cannot open: {err}") from err
        self._db.row_factory = sqlite3.Row
        try:
            self._check_ours()  # before WAL mode, which rewrites the file's header
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._migrate()
        except sqlite3.Error as err:
            self._db.close()
            raise ConfigError(f"records database {self.path}: {err}") from err

    def __enter__(self) -> Records:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield self._db
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def _check_ours(self) -> None:
        """Refuse a database of another tool (tables, no schema version of ours), or one whose
        records table lacks the columns of its version: nothing is changed in it."""
        version = self._version()
        tables = {
            row[0] for row in self._db.execute("SELECT name FROM sqlite_master WHERE type='table'")
        }
        if version == 0 and tables:
            raise ConfigError(
                f"records database {self.path}: holds tables of another tool "
                f"({', '.join(sorted(tables))}), not armcal records; give --db another file"
            )
        if version == SCHEMA_VERSION:
            columns = {row[1] for row in self._db.execute("PRAGMA table_info(records)")}
            missing = [c for c in _COLUMNS if c not in columns]
            if missing:
                raise ConfigError(
                    f"records database {self.path}: its records table lacks column(s) "
                    f"{', '.join(missing)}: damaged, or not written by armcal; give --db "
                    "another file"
                )

    def _version(self) -> int:
        return int(self._db.execute("PRAGMA user_version").fetchone()[0])

    def _migrate(self) -> None:
        if self._version() == SCHEMA_VERSION:
            return
        with self._transaction() as db:
            version = self._version()  # another process may have migrated meanwhile
            if version > SCHEMA_VERSION:
                raise ConfigError(
                    f"records database {self.path} has schema {version}; this armcal knows "
                    f"{SCHEMA_VERSION}: upgrade armcal"
                )
            for step in range(version, SCHEMA_VERSION):
                for statement in MIGRATIONS[step].split(";"):
                    if statement.strip():
                        db.execute(statement)
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    @property
    def schema_version(self) -> int:
        return self._version()

    @contextmanager
    def _said(self, doing: str) -> Iterator[None]:
        """sqlite's errors (a corrupt file, a missing column, a read-only or full disk) and
        rows of another tool as one message naming the database and what to do."""
        try:
            yield
        except (sqlite3.Error, KeyError, IndexError, TypeError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise
            raise ConfigError(
                f"records database {self.path}: cannot {doing}: {err}; is it an armcal records "
                "database, on a writable disk with room? (--db names another)"
            ) from err

    def add(self, record: Record) -> int:
        """Record one job in a single transaction; returns its id."""
        with self._said("record the job"):
            return self._add(record)

    def _add(self, record: Record) -> int:
        placeholders = ", ".join("?" * len(_COLUMNS))
        with self._transaction() as db:
            cursor = db.execute(
                f"INSERT INTO records ({', '.join(_COLUMNS)}) VALUES ({placeholders})",
                _row(record, record.recorded_utc or utc_now()),
            )
        return int(cursor.lastrowid or 0)

    def get(self, record_id: int) -> Record:
        """:raises ConfigError: no such record."""
        with self._said("read the records"):
            row = self._db.execute("SELECT * FROM records WHERE id = ?", (record_id,)).fetchone()
            if row is None:
                raise ConfigError(f"no record {record_id} in {self.path}")
            return _record(row)

    def list(self, arm: str | None = None, kind: str | None = None) -> list[Record]:
        """Records, oldest first; only ``arm``'s and only of ``kind`` when given."""
        query, args = "SELECT * FROM records WHERE 1", list[str]()
        if arm is not None:
            query, args = query + " AND arm = ?", [*args, arm]
        if kind is not None:
            query, args = query + " AND kind = ?", [*args, kind]
        with self._said("read the records"), closing(
            self._db.execute(query + " ORDER BY id", args)
        ) as cursor:
            return [_record(row) for row in cursor]

    def previous_calibration(
        self, arm: str, encoder_serials: Sequence[int | None] | None
    ) -> Record | None:
        """The latest calibration of this arm: same name, and the same serial numbers where
        both records know them."""
        for record in reversed(self.list(arm, "calibration")):
            if same_encoders(record.encoder_serials, encoder_serials):
                return record
        return None


def same_encoders(a: Sequence[int | None] | None, b: Sequence[int | None] | None) -> bool:
    """False only when both name a serial number for some joint and they differ."""
    if a is None or b is None:
        return True
    return all(x is None or y is None or x == y for x, y in zip(a, b, strict=True))
