"""The calibration records: every completed calibration and verification, in SQLite or PostgreSQL.

One row of ``records`` per job: the arm's identity (profile name and, where the drivers read
them, the six encoder serial numbers), the verdict, the tolerances and the headline figures as
columns, the rest of the figures, the pose data (so two records can be compared on each other's
poses), the files written with the parameter file's hash and the journal's hash. The parameters
are rows of ``parameters`` (record, name, unit, value, sigma, held); the view
``parameter_history`` joins the two for BI tools (``docs/formats.md``).

Where: ``--db`` (a path, or ``postgresql://user@host:port/db``), else ``$ARMCAL_DB``, else
``$XDG_DATA_HOME/armcal/records.sqlite`` (``~/.local/share/armcal/records.sqlite``). SQLite is
the embedded default; a PostgreSQL server (psycopg 3) is a fleet's shared database. Both hold
one schema, brought up to date by :data:`MIGRATIONS` inside one transaction when opened (the
version is ``PRAGMA user_version`` in SQLite, the table ``armcal_schema`` in PostgreSQL). Writes
are single transactions (SQLite: WAL mode, ``synchronous=FULL``, a busy timeout), so a process
killed mid-write leaves the database as it was before that write, and several processes record
at once.
"""

from __future__ import annotations

import json
import math
import os
import re
import sqlite3
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol
from urllib.parse import parse_qsl, unquote, urlencode, urlsplit, urlunsplit

import numpy as np

from armcal.base.clock import utc_now
from armcal.base.errors import ConfigError
from armcal.calib.parameters import NAMES, UNITS
from armcal.calib.posedata import PoseData
from armcal.drivers.base import same_encoders

ENV_VAR = "ARMCAL_DB"
#: Seconds a writer waits for another process's transaction before giving up.
BUSY_TIMEOUT_S = 30.0
#: URL schemes of a PostgreSQL server; any other ``scheme://`` is refused.
POSTGRES_SCHEMES = ("postgresql", "postgres")
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")

#: Headline figures kept as columns of ``records`` (taken from :attr:`Record.figures`), as
#: migration 3 made them; :data:`HEADLINE` has those of later migrations too.
HEADLINE_V3 = (
    "objective_before_mm",
    "validation_objective_mm",
    "condition_number",
    "worst_point_um",
    "median_point_um",
    "worst_length_um",
    "median_length_um",
    "max_deviation_mm",
    "max_length_error_mm",
)
HEADLINE = (*HEADLINE_V3, "prediction_method")


class _Database(Protocol):
    """What a migration step written in Python is given."""

    def execute(self, sql: str, args: Sequence[Any] = ()) -> Any: ...

    def allow_kinds(self, kinds: Sequence[str]) -> None: ...


#: The kinds of record (``records.kind``'s CHECK constraint since the reverification's migration).
KINDS = ("calibration", "verification", "reverification")


def _kind_check(kinds: Sequence[str]) -> str:
    return "CHECK (kind IN ({}))".format(", ".join(f"'{k}'" for k in kinds))


def _allow_reverification(db: _Database) -> None:
    """Version 4 -> 5: ``kind`` may also be ``reverification`` (ISO 10360-12, docs/iso10360.md):
    each backend relaxes its CHECK constraint its own way."""
    db.allow_kinds(KINDS)


def _parameters_to_rows(db: _Database) -> None:
    """Version 2 -> 3: the JSON parameter list, std and held of each record become rows, and
    the headline figures and a verification's outcome and tolerances columns."""
    rows = db.execute("SELECT id, parameters, std, held, figures FROM records").fetchall()
    for row in rows:
        values, std, held = (json.loads(row[k]) for k in ("parameters", "std", "held"))
        figures = json.loads(row["figures"])
        for i, name in enumerate(NAMES):
            db.execute(
                "INSERT INTO parameters (record, name, unit, value, sigma, held) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (row["id"], name, UNITS[i], float(values[i]), std.get(name), name in held),
            )
        columns = {k: figures.get(k) for k in (*HEADLINE_V3, "passed", "tol_point_mm")}
        columns["tol_length_mm"] = figures.get("tol_length_mm")
        db.execute(
            f"UPDATE records SET {', '.join(f'{k} = ?' for k in columns)} WHERE id = ?",
            (*columns.values(), row["id"]),
        )


#: Schema migrations: entry i brings version i to i + 1; each is SQL statements (SQLite's
#: spelling; :class:`_Postgres` translates the few differences) and Python steps, in order.
MIGRATIONS: tuple[tuple[str | Callable[[_Database], None], ...], ...] = (
    (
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
    ),
    (
        """
        ALTER TABLE records ADD COLUMN poses TEXT;
        CREATE INDEX records_by_arm ON records (arm, id);
        """,
    ),
    (
        """
        CREATE TABLE parameters (
            record INTEGER NOT NULL REFERENCES records (id),
            name TEXT NOT NULL,
            unit TEXT NOT NULL,
            value REAL NOT NULL,
            sigma REAL,
            held BOOLEAN NOT NULL,
            PRIMARY KEY (record, name)
        );
        ALTER TABLE records ADD COLUMN certificate TEXT;
        ALTER TABLE records ADD COLUMN parameter_file_sha256 TEXT;
        ALTER TABLE records ADD COLUMN verified_record INTEGER;
        ALTER TABLE records ADD COLUMN passed BOOLEAN;
        ALTER TABLE records ADD COLUMN tol_point_mm REAL;
        ALTER TABLE records ADD COLUMN tol_length_mm REAL;
        ALTER TABLE records ADD COLUMN session TEXT;
        ALTER TABLE records ADD COLUMN simulated BOOLEAN;
        ALTER TABLE records ADD COLUMN objective_before_mm REAL;
        ALTER TABLE records ADD COLUMN validation_objective_mm REAL;
        ALTER TABLE records ADD COLUMN condition_number REAL;
        ALTER TABLE records ADD COLUMN worst_point_um REAL;
        ALTER TABLE records ADD COLUMN median_point_um REAL;
        ALTER TABLE records ADD COLUMN worst_length_um REAL;
        ALTER TABLE records ADD COLUMN median_length_um REAL;
        ALTER TABLE records ADD COLUMN max_deviation_mm REAL;
        ALTER TABLE records ADD COLUMN max_length_error_mm REAL;
        CREATE INDEX records_by_parameter_file ON records (parameter_file_sha256);
        """,
        _parameters_to_rows,
        """
        ALTER TABLE records DROP COLUMN parameters;
        ALTER TABLE records DROP COLUMN std;
        ALTER TABLE records DROP COLUMN held;
        CREATE VIEW parameter_history AS
            SELECT r.id AS record, r.kind, r.recorded_utc, r.arm, r.encoder_serials, r.operator,
                   r.certificate, r.verdict, r.passed, r.objective_mm, r.data_sha256,
                   r.parameter_file_sha256, p.name, p.unit, p.value, p.sigma, p.held
            FROM records r JOIN parameters p ON p.record = r.id;
        """,
    ),
    (
        # the accuracy prediction's method (armcal.calib.volumetric.METHOD_VERSION): every
        # calibration recorded before the column was predicted by method 1
        """
        ALTER TABLE records ADD COLUMN prediction_method REAL;
        UPDATE records SET prediction_method = 1 WHERE kind = 'calibration';
        """,
    ),
    (_allow_reverification,),
)
SCHEMA_VERSION = len(MIGRATIONS)


@dataclass(frozen=True)
class Location:
    """Where the records are: a SQLite file (``path``) or a PostgreSQL URL (``url``);
    ``explicit`` when the user named it (``--db`` or ``$ARMCAL_DB``)."""

    path: Path | None = None
    url: str | None = None
    explicit: bool = True

    def __str__(self) -> str:
        return str(self.path) if self.url is None else redacted(self.url)

    def scrub(self, text: str) -> str:
        """``text`` (a driver's error, say) with this location's password replaced by ``***``."""
        for secret in _passwords(self.url or ""):
            text = text.replace(secret, "***")
        return text


def _is_password(key: str) -> bool:
    return "password" in key.lower()


def redacted(url: str) -> str:
    """``url`` with its password removed, from the user-info (``bob:pw@``) and from the query
    (``?password=pw``, any key naming a password): what every message and record shows."""
    try:
        parts = urlsplit(url)
    except ValueError:
        return url.split("://", 1)[0] + "://..."
    netloc = parts.netloc.rpartition("@")
    user = netloc[0].partition(":")[0]
    shown = f"{user}@{netloc[2]}" if netloc[1] else netloc[2]
    query = [(k, "***" if _is_password(k) else v) for k, v in parse_qsl(parts.query, True)]
    return urlunsplit(parts._replace(netloc=shown, query=urlencode(query, safe="*")))


def _passwords(url: str) -> list[str]:
    """Every password in ``url``, as written and decoded, longest first."""
    found: list[str] = []
    userinfo = url.split("://", 1)[-1].split("/", 1)[0].rpartition("@")[0]
    if ":" in userinfo:
        found.append(userinfo.partition(":")[2])
    query = url.partition("?")[2].partition("#")[0]
    for item in query.split("&"):
        key, _, value = item.partition("=")
        if _is_password(unquote(key)):
            found.append(value)
    found += [unquote(secret) for secret in found]
    return sorted({secret for secret in found if secret}, key=len, reverse=True)


def default_path(environ: Mapping[str, str] = os.environ) -> Path:
    """The user's data directory's records file."""
    data_home = environ.get("XDG_DATA_HOME", "")
    if not os.path.isabs(data_home):  # the XDG spec: a relative path is to be ignored
        data_home = str(Path.home() / ".local" / "share")
    return Path(data_home) / "armcal" / "records.sqlite"


def locate(db: str | Path | None, environ: Mapping[str, str] = os.environ) -> Location:
    """``db``, else ``$ARMCAL_DB``, else the default file.

    :raises ConfigError: a URL of another scheme than ``postgresql://``.
    """
    text = str(db) if db is not None else environ.get(ENV_VAR)
    if not text:
        return Location(path=default_path(environ), explicit=False)
    if _URL.match(text):
        scheme = text.split(":", 1)[0].lower()
        if scheme not in POSTGRES_SCHEMES:
            raise ConfigError(
                f"records database {text.split('://', 1)[0]}://...: unknown scheme {scheme!r} "
                "(a file path, or postgresql://user@host:port/db)"
            )
        try:
            parts = urlsplit(text)
            parts.port  # noqa: B018  (a port that is not a number raises here)
        except ValueError:  # the message would hold the URL, password and all
            raise ConfigError(
                f"records database {scheme}://...: not a valid URL "
                "(postgresql://user@host:port/db; an IPv6 host in brackets)"
            ) from None
        return Location(url=text)
    return Location(path=Path(text))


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
    #: Every figure (the :data:`HEADLINE` ones are also columns).
    figures: dict[str, Any] = field(default_factory=dict)
    #: Absolute paths: ``parameter_file``, ``journal``, ``report`` (the record's own folder).
    files: dict[str, Any] = field(default_factory=dict)
    #: The pose data, so records can be compared on each other's poses (None: not kept).
    poses: PoseData | None = None
    id: int | None = None
    recorded_utc: str = ""
    #: The certificate number of the record's report.
    certificate: str | None = None
    #: SHA-256 of the parameter file written (a calibration) or verified (a verification).
    parameter_file_sha256: str | None = None
    #: A verification: the id of the calibration that wrote the verified parameter file.
    verified_record: int | None = None
    #: The verdict: every judged figure within its tolerance (a calibration or a verification).
    passed: bool | None = None
    tol_point_mm: float | None = None
    tol_length_mm: float | None = None
    #: How the poses came: ``new``, ``resumed`` or ``reidentified`` (None: a pose file).
    session: str | None = None
    simulated: bool = False

    def identity(self) -> str:
        """The arm's name and, when known, its serial numbers: ``table1 [11, 12, ...]``."""
        if self.encoder_serials is None:
            return self.arm
        return f"{self.arm} {list(self.encoder_serials)}"

    def parameter_rows(self) -> list[dict[str, Any]]:
        """The parameters as the ``parameters`` table holds them."""
        return [
            {
                "name": name,
                "unit": UNITS[i],
                "value": float(self.parameters[i]),
                "sigma": self.std.get(name),
                "held": name in self.held,
            }
            for i, name in enumerate(NAMES)
        ]

    def to_dict(self) -> dict[str, Any]:
        """Everything recorded but the poses, as JSON values (``armcal history --json``)."""
        columns = {k: getattr(self, k) for k in _COLUMNS if k not in ("figures", "poses")}
        columns["encoder_serials"] = (
            None if self.encoder_serials is None else list(self.encoder_serials)
        )
        return {
            "id": self.id,
            **columns,
            **{k: self.figures.get(k) for k in HEADLINE},
            "figures": self.figures,
            "parameters": self.parameter_rows(),
            "poses": None if self.poses is None else len(self.poses),
        }


_COLUMNS = (
    "kind", "recorded_utc", "arm", "encoder_serials", "operator", "software_version",
    "data_sha256", "journal_sha256", "objective_mm", "figures", "files", "verdict", "poses",
    "certificate", "parameter_file_sha256", "verified_record", "passed", "tol_point_mm",
    "tol_length_mm", "session", "simulated",
)  # fmt: skip
_JSON = ("figures", "files")
_PARAMETER_COLUMNS = {"record", "name", "unit", "value", "sigma", "held"}
#: What a message about a records database that cannot be used tells the user to do.
_WHAT_TO_DO = (
    "is it armcal's records database, on a writable disk with room? Restore it from a backup, "
    "or give --db (or $ARMCAL_DB) another one"
)


def _number(value: Any) -> float | None:
    """A figure for a REAL column: None for what is not a finite number."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return None
    return float(value)


def _row(record: Record, recorded_utc: str) -> dict[str, Any]:
    values: dict[str, Any] = {k: getattr(record, k) for k in _COLUMNS}
    values["recorded_utc"] = recorded_utc
    if record.encoder_serials is not None:
        values["encoder_serials"] = json.dumps(list(record.encoder_serials))
    if record.poses is not None:
        readings, seats = record.poses.readings_deg.tolist(), record.poses.seats.tolist()
        values["poses"] = json.dumps({"readings_deg": readings, "seat": seats})
    for key in _JSON:
        values[key] = json.dumps(values[key])
    values["objective_mm"] = float(record.objective_mm)
    values |= {k: _number(record.figures.get(k)) for k in HEADLINE}
    return values


def _record(row: Mapping[str, Any], parameters: Sequence[Mapping[str, Any]]) -> Record:
    serials, poses = row["encoder_serials"], row["poses"]
    pose_data = None
    if poses is not None:
        doc = json.loads(poses)
        pose_data = PoseData(np.array(doc["readings_deg"]), np.array(doc["seat"]))
    by_name = {p["name"]: p for p in parameters}
    passed = row["passed"]
    return Record(
        kind=row["kind"],
        arm=row["arm"],
        parameters=np.array([by_name[n]["value"] for n in NAMES], dtype=float),
        std={n: p["sigma"] for n, p in by_name.items() if p["sigma"] is not None},
        held=[n for n in NAMES if by_name[n]["held"]],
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
        id=int(row["id"]),
        recorded_utc=row["recorded_utc"],
        certificate=row["certificate"],
        parameter_file_sha256=row["parameter_file_sha256"],
        verified_record=row["verified_record"],
        passed=None if passed is None else bool(passed),
        tol_point_mm=row["tol_point_mm"],
        tol_length_mm=row["tol_length_mm"],
        session=row["session"],
        simulated=bool(row["simulated"]),
    )


def _no_folder(path: Path) -> ConfigError:
    """A database named in a folder that does not exist: a typo is refused, not created."""
    return ConfigError(f"records database {path}: no folder {path.parent} (make it first)")


class _SQLite:
    """A SQLite file: WAL, ``synchronous=FULL``, a busy timeout, ``BEGIN IMMEDIATE``."""

    errors: tuple[type[Exception], ...] = (sqlite3.DatabaseError,)

    def __init__(self, path: Path, create: bool, explicit: bool) -> None:
        self.path = path
        if path.is_dir():
            raise ConfigError(f"records database {path}: a folder, not a database file")
        if not path.parent.is_dir():
            if explicit:  # a typo is refused, not created
                raise _no_folder(path)
            if create:
                try:
                    path.parent.mkdir(parents=True, exist_ok=True)
                except OSError as err:
                    raise ConfigError(f"records database {path}: cannot open: {err}") from err
        where = str(path) if create or path.exists() else ":memory:"  # reading: nothing yet
        try:
            self.db = sqlite3.connect(where, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        except sqlite3.Error as err:
            raise ConfigError(f"records database {path}: cannot open: {err}") from err
        self.db.row_factory = sqlite3.Row

    def prepare(self) -> None:
        """WAL and full sync: after :meth:`Records._check_ours`, as WAL mode rewrites the file's
        header."""
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")

    def allow_kinds(self, kinds: Sequence[str]) -> None:
        """SQLite cannot alter a CHECK constraint: ``records`` is rebuilt with the new one
        (SQLite's own procedure; foreign keys are not enforced here, the views and indexes are
        made again, AUTOINCREMENT's counter moves with the table's name)."""
        (sql,) = self.db.execute(
            "SELECT sql FROM sqlite_master WHERE type = 'table' AND name = 'records'"
        ).fetchone()
        rebuilt, found = re.subn(r"CHECK \(kind IN \([^)]*\)\)", _kind_check(kinds), sql)
        if found != 1:
            raise sqlite3.DatabaseError("records.kind has no CHECK constraint to relax")
        again = [
            (row[0], row[1], row[2])
            for row in self.db.execute(
                "SELECT type, name, sql FROM sqlite_master WHERE type IN ('view', 'index') "
                "AND sql IS NOT NULL AND (type = 'view' OR tbl_name = 'records')"
            )
        ]
        for kind, name, _ in again:
            if kind == "view":
                self.db.execute(f"DROP VIEW {name}")
        self.db.execute(rebuilt.replace("CREATE TABLE records", "CREATE TABLE records_new", 1))
        self.db.execute("INSERT INTO records_new SELECT * FROM records")
        self.db.execute("DROP TABLE records")
        self.db.execute("ALTER TABLE records_new RENAME TO records")
        for _, _, made in again:
            self.db.execute(made)

    def tables(self) -> set[str]:
        return {
            row[0] for row in self.db.execute("SELECT name FROM sqlite_master WHERE type='table'")
        }

    def columns(self, table: str) -> set[str]:
        return {row[1] for row in self.db.execute(f"PRAGMA table_info({table})")}

    def damage(self) -> str | None:
        """What ``quick_check`` finds wrong with the file (None: nothing), at every opening."""
        found = str(self.db.execute("PRAGMA quick_check(1)").fetchone()[0])
        return None if found == "ok" else " ".join(found.split())

    def foreign(self, tables: set[str]) -> set[str]:
        """Of a file with no armcal schema, the tables that make it another tool's: any."""
        return tables

    def execute(self, sql: str, args: Sequence[Any] = ()) -> Any:
        return self.db.execute(sql, tuple(args))

    @contextmanager
    def transaction(self) -> Iterator[None]:
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    def version(self) -> int:
        return int(self.db.execute("PRAGMA user_version").fetchone()[0])

    def set_version(self, version: int) -> None:
        self.db.execute(f"PRAGMA user_version = {int(version)}")

    def lock_schema(self) -> None:
        """``BEGIN IMMEDIATE`` already holds the write lock."""

    def check_writable(self) -> None:
        """A write tried for real and rolled back: a read-only file, folder or mount opens, and
        even takes the write lock, but cannot be written."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            self.set_version(self.version())
        except sqlite3.DatabaseError as err:
            raise ConfigError(f"records database {self.path}: not writable: {err}") from err
        finally:
            self.db.execute("ROLLBACK")

    def close(self) -> None:
        self.db.close()


class _Postgres:
    """A PostgreSQL server through psycopg 3 (autocommit; transactions are explicit)."""

    #: SQLite spellings the migrations use, and PostgreSQL's.
    _SPELLING = (
        (re.compile(r"INTEGER PRIMARY KEY AUTOINCREMENT"), "BIGSERIAL PRIMARY KEY"),
        (re.compile(r"\bREAL\b"), "DOUBLE PRECISION"),
        (re.compile(r"\?"), "%s"),
    )

    def __init__(self, location: Location) -> None:
        import psycopg
        from psycopg.rows import dict_row

        self.path = location
        self.errors: tuple[type[Exception], ...] = (psycopg.Error,)
        try:
            self.db = psycopg.connect(
                str(location.url), autocommit=True, row_factory=dict_row, connect_timeout=10
            )
        except psycopg.Error as err:
            why = location.scrub(str(err))
            raise ConfigError(f"records database {location}: cannot connect: {why}") from None

    def prepare(self) -> None:
        """Nothing to set: the server's own settings hold."""

    def tables(self) -> set[str]:
        found = self.execute(
            "SELECT table_name AS t FROM information_schema.tables "
            "WHERE table_schema = current_schema()"
        )
        return {row["t"] for row in found.fetchall()}

    def columns(self, table: str) -> set[str]:
        found = self.execute(
            "SELECT column_name AS c FROM information_schema.columns "
            "WHERE table_schema = current_schema() AND table_name = ?",
            (table,),
        )
        return {row["c"] for row in found.fetchall()}

    def damage(self) -> str | None:
        """The server keeps its own files whole."""
        return None

    def foreign(self, tables: set[str]) -> set[str]:
        """Other tools' tables are at home in a server database: only our names taken count."""
        return tables & {"records", "parameters"}

    def allow_kinds(self, kinds: Sequence[str]) -> None:
        """The column's CHECK constraint (PostgreSQL names it ``records_kind_check``) replaced."""
        self.execute("ALTER TABLE records DROP CONSTRAINT records_kind_check")
        self.execute(f"ALTER TABLE records ADD CONSTRAINT records_kind_check {_kind_check(kinds)}")

    def execute(self, sql: str, args: Sequence[Any] = ()) -> Any:
        for pattern, spelling in self._SPELLING:
            sql = pattern.sub(spelling, sql)
        return self.db.execute(sql, tuple(args))  # type: ignore[call-overload]

    @contextmanager
    def transaction(self) -> Iterator[None]:
        with self.db.transaction():
            yield

    def version(self) -> int:
        found = self.execute("SELECT to_regclass('armcal_schema') AS t").fetchone()
        if found["t"] is None:
            return 0
        row = self.execute("SELECT version FROM armcal_schema").fetchone()
        return 0 if row is None else int(row["version"])

    def set_version(self, version: int) -> None:
        self.execute("DELETE FROM armcal_schema")
        self.execute("INSERT INTO armcal_schema (version) VALUES (?)", (version,))

    def check_writable(self) -> None:
        found = self.execute(
            "SELECT has_table_privilege('records', 'INSERT') AS r, "
            "has_table_privilege('parameters', 'INSERT') AS p"
        ).fetchone()
        if not (found["r"] and found["p"]):
            raise ConfigError(f"records database {self.path}: no permission to insert")

    def lock_schema(self) -> None:
        """One migrating process at a time (a lock held until the transaction ends)."""
        self.execute("SELECT pg_advisory_xact_lock(?)", (0x61726D63,))  # "armc"
        self.execute("CREATE TABLE IF NOT EXISTS armcal_schema (version INTEGER NOT NULL)")

    def close(self) -> None:
        self.db.close()


class Records:
    """The records database; use as a context manager, or call :meth:`close`.

    ``create`` False opens for reading: a SQLite file that does not exist yet is not made (it
    holds no records). ``upto`` migrates only that far (for the migrations' tests).

    :raises ConfigError: an unknown URL scheme, a path whose folder does not exist (when named
        explicitly), a server that cannot be reached, a database that is not armcal's or is of
        a newer schema.
    """

    def __init__(
        self,
        db: str | Path | Location | None = None,
        *,
        create: bool = True,
        upto: int = SCHEMA_VERSION,
    ) -> None:
        self.location = db if isinstance(db, Location) else locate(db)
        self._db: _SQLite | _Postgres
        if self.location.url is not None:
            self._db = _Postgres(self.location)
        else:
            assert self.location.path is not None
            self._db = _SQLite(self.location.path, create, self.location.explicit)
        try:
            self._check_ours()
            self._db.prepare()
            self._migrate(upto)
        except self._db.errors as err:
            self._db.close()
            why = self.location.scrub(str(err))
            raise ConfigError(f"records database {self.location}: {why}; {_WHAT_TO_DO}") from None
        except ConfigError:
            self._db.close()
            raise

    def _check_ours(self) -> None:
        """Refuse, changing nothing, a database of another tool (SQLite: any table and no
        schema version of ours; PostgreSQL, where other tools' tables are at home: our tables'
        names taken), one of our version whose tables lack a column, or a damaged SQLite file
        (``quick_check`` at every opening, so it is found before the work, not after it)."""
        damage = self._db.damage()
        if damage is not None:
            raise ConfigError(
                f"records database {self.location}: damaged ({damage}); {_WHAT_TO_DO}"
            )
        version, tables = self._db.version(), self._db.tables() - {"armcal_schema"}
        foreign = self._db.foreign(tables)
        if version == 0 and foreign:
            raise ConfigError(
                f"records database {self.location}: holds tables of another tool "
                f"({', '.join(sorted(foreign))}) and no armcal schema; give --db another "
                "database"
            )
        if version != SCHEMA_VERSION:
            return
        expected = {"records": {"id", *_COLUMNS, *HEADLINE}, "parameters": _PARAMETER_COLUMNS}
        for table, columns in expected.items():
            missing = sorted(columns - self._db.columns(table))
            if missing:
                raise ConfigError(
                    f"records database {self.location}: its {table} table lacks "
                    f"{', '.join(missing)}: damaged, or not armcal's; {_WHAT_TO_DO}"
                )

    @property
    def path(self) -> Location | Path:
        """The file, or the server's location (password left out), for messages."""
        return self.location.path or self.location

    def __enter__(self) -> Records:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._db.close()

    def _migrate(self, upto: int) -> None:
        if self._db.version() == upto:
            return
        with self._db.transaction():
            self._db.lock_schema()
            version = self._db.version()  # another process may have migrated meanwhile
            if version > SCHEMA_VERSION:
                raise ConfigError(
                    f"records database {self.location} has schema {version}; this armcal "
                    f"knows {SCHEMA_VERSION}: upgrade armcal"
                )
            for step in range(version, upto):
                for part in MIGRATIONS[step]:
                    if callable(part):
                        part(self._db)
                        continue
                    for statement in part.split(";"):
                        if statement.strip():
                            self._db.execute(statement)
            self._db.set_version(max(version, upto))

    @property
    def schema_version(self) -> int:
        return self._db.version()

    def execute(self, sql: str, args: Sequence[Any] = ()) -> Any:
        """One SQL statement in SQLite's spelling (``?`` placeholders), for tests and tools."""
        return self._db.execute(sql, args)

    @contextmanager
    def _said(self, doing: str) -> Iterator[None]:
        """The database's own errors (a corrupt file, a read-only or full disk, rows of another
        tool) as one message naming the database and what to do, never a traceback."""
        errors: tuple[type[Exception], ...] = (*self._db.errors, LookupError, TypeError, ValueError)
        try:
            yield
        except errors as err:
            if isinstance(err, ConfigError):
                raise
            why = self.location.scrub(str(err))
            raise ConfigError(
                f"records database {self.location}: cannot {doing}: {why}; {_WHAT_TO_DO}"
            ) from None

    def add(self, record: Record) -> int:
        """Record one job, its parameters included, in a single transaction; returns its id."""
        with self._said("record the job"):
            return self._add(record)

    def _add(self, record: Record) -> int:
        values = _row(record, record.recorded_utc or utc_now())
        placeholders = ", ".join("?" * len(values))
        with self._db.transaction():
            cursor = self._db.execute(
                f"INSERT INTO records ({', '.join(values)}) VALUES ({placeholders}) RETURNING id",
                list(values.values()),
            )
            record_id = int(cursor.fetchone()["id"])
            for row in record.parameter_rows():
                self._db.execute(
                    "INSERT INTO parameters (record, name, unit, value, sigma, held) "
                    "VALUES (?, ?, ?, ?, ?, ?)",
                    (record_id, *row.values()),
                )
        return record_id

    def _select(self, where: str, args: Sequence[Any]) -> list[Record]:
        with self._said("read the records"):
            return self._read(where, args)

    def _read(self, where: str, args: Sequence[Any]) -> list[Record]:
        rows = self._db.execute(f"SELECT * FROM records WHERE {where} ORDER BY id", args)
        rows = rows.fetchall()
        if not rows:
            return []
        ids = [row["id"] for row in rows]
        first, last = min(ids), max(ids)
        parameters: dict[int, list[Mapping[str, Any]]] = {}
        found = self._db.execute(
            "SELECT * FROM parameters WHERE record BETWEEN ? AND ?", (first, last)
        )
        for p in found.fetchall():
            parameters.setdefault(int(p["record"]), []).append(p)
        return [_record(row, parameters[int(row["id"])]) for row in rows]

    def get(self, record_id: int) -> Record:
        """:raises ConfigError: no such record."""
        found = self._select("id = ?", (record_id,))
        if not found:
            raise ConfigError(f"no record {record_id} in {self.location}")
        return found[0]

    def list(self, arm: str | None = None, kind: str | None = None) -> list[Record]:
        """Records, oldest first; only ``arm``'s and only of ``kind`` when given."""
        where, args = "1 = 1", list[str]()
        if arm is not None:
            where, args = where + " AND arm = ?", [*args, arm]
        if kind is not None:
            where, args = where + " AND kind = ?", [*args, kind]
        return self._select(where, args)

    def previous_calibration(
        self, arm: str, encoder_serials: Sequence[int | None] | None
    ) -> Record | None:
        """The latest calibration of this arm: same name, and the same serial numbers where
        both records know them."""
        for record in reversed(self.list(arm, "calibration")):
            if same_encoders(record.encoder_serials, encoder_serials):
                return record
        return None

    def check_writable(self) -> None:
        """:raises ConfigError: a record could not be written here (checked before the work)."""
        self._db.check_writable()

    def calibration_of(self, parameter_file_sha256: str) -> Record | None:
        """The latest calibration that wrote a parameter file of this hash (None: none)."""
        found = self._select(
            "kind = 'calibration' AND parameter_file_sha256 = ?", (parameter_file_sha256,)
        )
        return found[-1] if found else None


def check_writable(db: str | Path | Location | None) -> None:
    """Before the work: could a job be recorded at ``db`` (as :class:`Records` takes it)? Tried
    for real, and nothing is made: a database that does not exist yet is not created (its
    folder, or the nearest one that exists, must take a file), so a job refused after this
    check leaves no empty database behind.

    :raises ConfigError: naming the database and why.
    """
    location = db if isinstance(db, Location) else locate(db)
    path = location.path
    if path is None or path.exists():
        with Records(location) as records:
            records.check_writable()
        return
    if location.explicit and not path.parent.is_dir():
        raise _no_folder(path)
    folder = next(p for p in path.parents if p.exists())
    try:
        with tempfile.TemporaryFile(dir=folder):  # the file the database would be
            pass
    except OSError as err:
        raise ConfigError(f"records database {path}: cannot be made in {folder}: {err}") from err
