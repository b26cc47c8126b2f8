"""The run store: one SQLite file per study output folder, every finished run committed
the moment it ends.

Schema (``SCHEMA_VERSION``)
---------------------------
``meta(name, value)``
    ``schema_version``, ``model_version`` (of the last writer), ``engine_version``,
    ``created_at``, ``study`` (the last study's name).
``runs``
    One row per run, keyed by :func:`run_key` (sha256 of the complete parameter set
    ``params.flat()``, the seed inside it, the solver, the dyno settings, the compensation
    and the model version). Scalar results as JSON: ``metrics``, ``dyno``, ``compensation``;
    ``inputs`` holds what the key was made of. ``status`` is ``ok`` or ``failed`` (with
    ``message``). ``UNIQUE`` key + ``INSERT OR IGNORE``: a run is never stored twice and a
    stored run never replaced (``replace_failed`` retries failed ones only).
``arrays``
    Bulky arrays (the PSD: f, psd; the dyno points) as one ``.npz`` blob per run, out of
    the main table, with its ``sha256``.
``attempts``
    Append-only log: one row each time a result reaches the store (stored or ignored as a
    duplicate): the evidence that nothing was simulated twice.

Checksums (schema 2): ``runs.checksum`` is the sha256 of the row's stored values and
``arrays.sha256`` that of the blob; every read checks them (a flipped byte that SQLite's
``PRAGMA integrity_check`` does not see is a :class:`~engine.errors.StoreError` naming the
run). A schema-1 store is migrated when opened for writing (columns added, checksums of
the rows that read cleanly filled in) and read as it is when opened read-only (its rows
are then checked by decoding them). :meth:`RunStore.verify` checks a whole store,
:meth:`RunStore.drop` deletes damaged runs, :func:`salvage_store` moves a store SQLite
cannot read aside and copies every run that can still be read into a new one.

WAL journal mode: readers (the app) read while a run writes. Only the process that
drives the executor writes (one per folder: :mod:`engine.study.lock`); workers return
plain dicts.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sqlite3
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from engine.errors import StoreError, StoreUnreadable, StudyError
from engine.io import dumps
from engine.study.records import RunRecord

SCHEMA_VERSION = 2
STORE_NAME = "runs.sqlite"

#: engine sources whose change changes a simulation's numbers (part of the model version)
_MODEL_FILES = (
    "params.py",
    "simulate.py",
    "excitation.py",
    "signal.py",
    "characteristic.py",
    "modes.py",  # decides the fast solver's refusals
)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    message TEXT NOT NULL DEFAULT '',
    seed INTEGER,
    inputs TEXT NOT NULL,
    metrics TEXT NOT NULL DEFAULT '{}',
    dyno TEXT NOT NULL DEFAULT '[]',
    compensation TEXT,
    wall_s REAL,
    worker TEXT,
    model_version TEXT NOT NULL,
    created_at REAL NOT NULL,
    checksum TEXT
);
CREATE TABLE IF NOT EXISTS arrays (
    key TEXT PRIMARY KEY REFERENCES runs(key) ON DELETE CASCADE,
    npz BLOB NOT NULL,
    sha256 TEXT
);
CREATE TABLE IF NOT EXISTS attempts (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    key TEXT NOT NULL,
    status TEXT NOT NULL,
    stored INTEGER NOT NULL,
    worker TEXT,
    finished_at REAL NOT NULL
);
"""


def model_files() -> list[Path]:
    """The engine sources besides the compiled physics whose code is part of the model
    version (:data:`_MODEL_FILES`)."""
    root = Path(__file__).resolve().parent.parent
    return [root / name for name in _MODEL_FILES]


@lru_cache(maxsize=1)
def model_version() -> str:
    """``engine.__version__`` + a fingerprint of the physics, solver and simulation code.

    Any edit of the model's code gives a new version, hence new run keys: a stored run is
    only reused by the same model. Comments and docstrings do not count
    (:mod:`engine.fingerprint`).
    """
    from engine import __version__
    from engine.fingerprint import code_fingerprint, compiled_source_hash

    code = code_fingerprint(model_files())
    digest = hashlib.sha256(f"{compiled_source_hash()}:{code}".encode())
    return f"{__version__}+{digest.hexdigest()[:12]}"


def run_key(inputs: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON of a run's complete inputs (with the model version)."""
    text = dumps(
        {**inputs, "model_version": model_version()}, sort_keys=True, separators=(",", ":")
    )
    return hashlib.sha256(text.encode()).hexdigest()


def pack_arrays(arrays: Mapping[str, np.ndarray]) -> bytes:
    """Arrays -> compressed ``.npz`` bytes."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    return buf.getvalue()


def unpack_arrays(blob: bytes) -> dict[str, np.ndarray]:
    """``.npz`` bytes -> arrays (no pickles)."""
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


#: the ``runs`` columns a row's checksum covers, in order
_CHECKED = (
    "key",
    "status",
    "message",
    "seed",
    "inputs",
    "metrics",
    "dyno",
    "compensation",
    "wall_s",
    "worker",
    "model_version",
    "created_at",
)

#: what ``damperlab`` says about repairing a store, in every store error
REPAIR_HINT = "damperlab run STUDY --out FOLDER --repair"


def row_checksum(values: Sequence[Any]) -> str:
    """sha256 of a run row's stored values (the columns :data:`_CHECKED`, in order)."""
    return hashlib.sha256(json.dumps(list(values)).encode()).hexdigest()


def blob_checksum(blob: bytes) -> str:
    """sha256 of an arrays blob."""
    return hashlib.sha256(bytes(blob)).hexdigest()


def _text(raw: bytes) -> str:
    """SQLite text -> str that never fails: bytes that are not UTF-8 (garbage written into
    the file) survive as surrogates, so the row's checksum or JSON names the damage."""
    return raw.decode("utf-8", "surrogateescape")


def _connect(target: str | Path, **kwargs: Any) -> sqlite3.Connection:
    """Every connection of the store: foreign keys on (``arrays`` cascades with ``runs``)."""
    con = sqlite3.connect(target, timeout=30.0, **kwargs)
    con.text_factory = _text
    con.execute("PRAGMA foreign_keys=ON")
    return con


def _unreadable(path: Path, exc: BaseException) -> StoreUnreadable:
    return StoreUnreadable(
        f"run store {path} cannot be read by SQLite ({exc}); `{REPAIR_HINT}` moves it "
        "aside and starts a new one with every run that can still be read"
    )


def _write_error(path: Path, exc: BaseException, what: str) -> StoreError:
    """A write SQLite refused (full disk, read-only folder or file): one line, nothing lost."""
    return StoreError(
        f"run store {path}: cannot {what} ({exc}); every run stored before is kept: "
        "free space or make the folder writable, then run again (it resumes)"
    )


def _create_with_schema(path: Path) -> None:
    """Create the store beside ``path`` with its schema, then rename it into place, so a
    reader (the app) that sees the file always finds the tables."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.new")
    tmp.unlink(missing_ok=True)
    con = _connect(tmp)
    try:
        con.executescript(_SCHEMA)
        con.commit()
    finally:
        con.close()
    try:
        os.link(tmp, path)  # atomic, and never replaces a store another writer just made
    except FileExistsError:
        pass
    finally:
        tmp.unlink(missing_ok=True)


@dataclass
class StoreCheck:
    """What :meth:`RunStore.verify` found.

    ``integrity``: the messages of ``PRAGMA integrity_check`` (``["ok"]`` when clean;
    empty when not asked for); ``damaged``: run key -> why its stored data cannot be
    read; ``runs``: rows checked; ``unchecked``: rows without checksum (a schema-1 store
    read as it is: checked by decoding only).
    """

    path: Path
    runs: int = 0
    unchecked: int = 0
    integrity: list[str] = field(default_factory=list)
    damaged: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """No damaged run and a clean (or skipped) integrity check."""
        return not self.damaged and self.integrity in ([], ["ok"])


def _resolve(path: str | Path) -> Path:
    path = Path(path)
    if path.is_dir() or path.suffix == "":
        path = path / STORE_NAME
    return path


class RunStore:
    """The SQLite run store of one study output folder.

    Parameters
    ----------
    path : the ``.sqlite`` file, or a folder (then ``folder/runs.sqlite``)
    readonly : open for reading only (the app, the report); the file must exist

    A file SQLite cannot read raises :class:`~engine.errors.StoreUnreadable`; a write the
    file system refuses, :class:`~engine.errors.StoreError` (one line each).
    """

    def __init__(self, path: str | Path, *, readonly: bool = False):
        path = _resolve(path)
        self.path = path
        self.readonly = readonly
        if readonly and not path.is_file():
            raise StudyError(f"no run store at {path}: run the study first (damperlab run)")
        if path.exists() and not path.is_file():
            raise StoreError(f"run store {path} is not a file")
        self._con: sqlite3.Connection | None = None
        try:
            if readonly:
                self._con = _connect(f"file:{path}?mode=ro", uri=True)
                self._probe()
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                if not path.exists():
                    _create_with_schema(path)
                self._con = _connect(path, isolation_level=None)
                self._probe()
                self._con.execute("PRAGMA journal_mode=WAL")
                self._con.execute("PRAGMA synchronous=NORMAL")
                self._migrate()
                self._init_meta()
            self._con.execute("PRAGMA busy_timeout=30000")
        except OSError as exc:  # the folder cannot be made (read-only, full, a file)
            raise _write_error(path, exc, "create it") from None
        except sqlite3.DatabaseError as exc:
            if self._con is not None:
                self._con.close()
            if _is_write_refusal(exc):
                raise _write_error(
                    path, exc, "open it" if readonly else "open it for writing"
                ) from None
            raise _unreadable(path, exc) from None
        except BaseException:
            if self._con is not None:
                self._con.close()
            raise
        self._con.row_factory = sqlite3.Row

    def _probe(self) -> None:
        """Read the schema and the metadata: raises ``sqlite3.DatabaseError`` on a file
        that is not a database or whose first pages are damaged."""
        names = {r[0] for r in self._con.execute("SELECT name FROM sqlite_master")}
        if names and not {"meta", "runs", "arrays"} <= names:
            raise sqlite3.DatabaseError("not a damperlab run store (tables missing)")
        if names:
            self._con.execute("SELECT name, value FROM meta").fetchall()

    # ---- lifecycle -------------------------------------------------------------------

    def close(self) -> None:
        """Close the connection."""
        self._con.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _migrate(self) -> None:
        """Schema 1 -> 2: add the checksum columns and fill in the checksums of the rows
        that read cleanly (a row that does not is left without one: :meth:`verify` finds
        it by decoding)."""
        self._con.executescript(_SCHEMA)
        runs = {r[1] for r in self._con.execute("PRAGMA table_info(runs)")}
        arrays = {r[1] for r in self._con.execute("PRAGMA table_info(arrays)")}
        if "checksum" in runs and "sha256" in arrays:
            return
        with self._tx():
            if "checksum" not in runs:
                self._con.execute("ALTER TABLE runs ADD COLUMN checksum TEXT")
            if "sha256" not in arrays:
                self._con.execute("ALTER TABLE arrays ADD COLUMN sha256 TEXT")
            cols = ", ".join(_CHECKED)
            for row in self._con.execute(f"SELECT {cols} FROM runs").fetchall():
                if _row_problem(dict(zip(_CHECKED, row, strict=True))) is None:
                    self._con.execute(
                        "UPDATE runs SET checksum=? WHERE key=?", (row_checksum(row), row[0])
                    )
            for key, blob in self._con.execute("SELECT key, npz FROM arrays").fetchall():
                if _blob_problem(blob) is None:
                    self._con.execute(
                        "UPDATE arrays SET sha256=? WHERE key=?", (blob_checksum(blob), key)
                    )

    def _init_meta(self) -> None:
        from engine import __version__

        with self._tx():
            row = self._con.execute("SELECT value FROM meta WHERE name='schema_version'").fetchone()
            if row is not None and int(row[0]) > SCHEMA_VERSION:
                raise StudyError(
                    f"{self.path}: run store schema {row[0]}, this damperlab writes "
                    f"{SCHEMA_VERSION}; use another --out folder or a newer damperlab"
                )
            values = {
                "schema_version": str(SCHEMA_VERSION),
                "model_version": model_version(),
                "engine_version": __version__,
            }
            for k, v in values.items():
                self._con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (k, v))
            self._con.execute(
                "INSERT OR IGNORE INTO meta VALUES ('created_at', ?)", (str(time.time()),)
            )

    def _tx(self):
        con = self._con

        class _Tx:
            def __enter__(self_inner):
                con.execute("BEGIN IMMEDIATE")

            def __exit__(self_inner, typ, *_):
                if typ is None:
                    con.execute("COMMIT")
                elif con.in_transaction:
                    con.execute("ROLLBACK")

        return _Tx()

    # ---- writing ---------------------------------------------------------------------

    def set_meta(self, name: str, value: str) -> None:
        """Write one metadata entry."""
        try:
            with self._tx():
                self._con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (name, value))
        except sqlite3.DatabaseError as exc:
            raise self._failure(exc, "write its metadata") from None

    def _failure(self, exc: sqlite3.DatabaseError, what: str) -> StoreError:
        if _is_write_refusal(exc):
            return _write_error(self.path, exc, what)
        return _unreadable(self.path, exc)

    def put(
        self,
        key: str,
        inputs: Mapping[str, Any],
        outcome: Mapping[str, Any],
        *,
        replace_failed: bool = False,
    ) -> bool:
        """Store one finished run (one transaction, committed now).

        ``outcome``: the dict a worker returns (``ok``, ``message``, ``metrics``, ``dyno``,
        ``compensation``, ``arrays`` (npz bytes or None), ``wall_s``, ``worker``).
        Returns True when stored, False when the key was already there (ignored).
        A write SQLite refuses (disk full, read-only) raises :class:`StoreError` and stores
        nothing of this run (the transaction is rolled back).
        """
        status = "ok" if outcome.get("ok") else "failed"
        row = (
            key,
            status,
            str(outcome.get("message", ""))[:4000],
            inputs.get("params", {}).get("excitation.seed"),
            dumps(inputs, sort_keys=True),
            dumps(outcome.get("metrics", {})),
            dumps(outcome.get("dyno", [])),
            dumps(outcome.get("compensation")),
            outcome.get("wall_s"),
            outcome.get("worker"),
            model_version(),
            time.time(),
        )
        blob = outcome.get("arrays")
        try:
            with self._tx():
                if replace_failed:  # its arrays go with it (ON DELETE CASCADE)
                    self._con.execute("DELETE FROM runs WHERE key=? AND status='failed'", (key,))
                cur = self._con.execute(
                    f"INSERT OR IGNORE INTO runs ({', '.join(_CHECKED)}, checksum) "
                    "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (*row, row_checksum(row)),
                )
                stored = cur.rowcount == 1
                if stored and blob:
                    self._con.execute(
                        "INSERT OR IGNORE INTO arrays (key, npz, sha256) VALUES (?, ?, ?)",
                        (key, blob, blob_checksum(blob)),
                    )
                self._con.execute(
                    "INSERT INTO attempts (key, status, stored, worker, finished_at) "
                    "VALUES (?,?,?,?,?)",
                    (key, status, int(stored), outcome.get("worker"), time.time()),
                )
        except sqlite3.DatabaseError as exc:
            raise self._failure(exc, f"store run {key[:12]}") from None
        return stored

    def drop(self, keys: Iterable[str]) -> int:
        """Delete runs (their arrays go with them): the damaged runs ``--repair`` simulates
        again. Returns how many rows were deleted."""
        keys = list(keys)
        n = 0
        try:
            with self._tx():
                for key in keys:
                    n += self._con.execute("DELETE FROM runs WHERE key=?", (key,)).rowcount
                    self._con.execute("DELETE FROM arrays WHERE key=?", (key,))
        except sqlite3.DatabaseError as exc:
            raise self._failure(exc, "delete damaged runs") from None
        return n

    # ---- reading ---------------------------------------------------------------------

    def _query(self, sql: str, args: Sequence[Any] = ()) -> list[sqlite3.Row]:
        try:
            return self._con.execute(sql, args).fetchall()
        except sqlite3.DatabaseError as exc:
            raise _unreadable(self.path, exc) from None

    def _damaged(self, key: str, why: str) -> StoreError:
        return StoreError(
            f"run store {self.path}: run {key} cannot be read ({why}); `damperlab check "
            f"{self.path.parent}` lists the damaged runs, `{REPAIR_HINT}` simulates them again"
        )

    def meta(self) -> dict[str, str]:
        """The metadata table."""
        return {r[0]: r[1] for r in self._query("SELECT name, value FROM meta")}

    def keys(self, status: str | None = None) -> set[str]:
        """Stored run keys (optionally only ``ok`` or ``failed``)."""
        if status:
            return {r[0] for r in self._query("SELECT key FROM runs WHERE status=?", (status,))}
        return {r[0] for r in self._query("SELECT key FROM runs")}

    def _record(self, r: sqlite3.Row) -> RunRecord:
        row = dict(r)
        why = _stored_row_problem(row)
        if why is not None:
            raise self._damaged(str(row.get("key")), why)
        return _decode(row)

    def get(self, key: str, *, arrays: bool = False) -> RunRecord | None:
        """One run (with its arrays when ``arrays``), or None. Damaged data raises
        :class:`StoreError` naming the run."""
        rows = self._query("SELECT * FROM runs WHERE key=?", (key,))
        if not rows:
            return None
        out = self._record(rows[0])
        return out.with_arrays(self.arrays(key)) if arrays else out

    def get_many(self, keys: Iterable[str]) -> dict[str, RunRecord]:
        """Runs by key (missing keys left out; without arrays)."""
        keys = list(dict.fromkeys(keys))
        out: dict[str, RunRecord] = {}
        for i in range(0, len(keys), 500):
            chunk = keys[i : i + 500]
            q = self._query(
                f"SELECT * FROM runs WHERE key IN ({','.join('?' * len(chunk))})", chunk
            )
            for r in q:
                out[r["key"]] = self._record(r)
        return out

    def arrays(self, key: str) -> dict[str, np.ndarray]:
        """The arrays of a run ({} when it has none); a damaged blob raises
        :class:`StoreError` naming the run."""
        rows = self._query("SELECT * FROM arrays WHERE key=?", (key,))
        if not rows:
            return {}
        why = _stored_blob_problem(dict(rows[0]))
        if why is not None:
            raise self._damaged(key, why)
        return unpack_arrays(rows[0]["npz"])

    def count(self) -> dict[str, int]:
        """``{"ok": n, "failed": n}``."""
        out = {"ok": 0, "failed": 0}
        for status, n in self._query("SELECT status, COUNT(*) FROM runs GROUP BY status"):
            out[status] = n
        return out

    def attempts(self) -> list[dict[str, Any]]:
        """The append-only attempt log, oldest first."""
        return [dict(r) for r in self._query("SELECT * FROM attempts ORDER BY id")]

    # ---- checking --------------------------------------------------------------------

    def verify(self, *, integrity: bool = True) -> StoreCheck:
        """Check the store: ``PRAGMA integrity_check`` (when ``integrity``) and every run's
        row and blob against their checksums (and by decoding them).

        Raises :class:`~engine.errors.StoreUnreadable` when SQLite cannot read the tables.
        """
        check = StoreCheck(self.path)
        if integrity:
            check.integrity = [str(r[0]) for r in self._query("PRAGMA integrity_check")]
        rows = self._query("SELECT * FROM runs")
        blobs = {str(r["key"]): dict(r) for r in self._query("SELECT * FROM arrays")}
        for r in rows:
            row = dict(r)
            key = str(row["key"])
            check.runs += 1
            if row.get("checksum") is None:
                check.unchecked += 1
            why = _stored_row_problem(row)
            if why is None and key in blobs:
                why = _stored_blob_problem(blobs[key])
            elif why is None and row["status"] == "ok" and _needs_arrays(row):
                why = "its arrays are missing"
            if why is not None:
                check.damaged[key] = why
        return check


def _needs_arrays(row: Mapping[str, Any]) -> bool:
    """An ``ok`` run whose metrics describe a spectrum has a stored PSD."""
    try:
        return "spectrum" in json.loads(row["metrics"] or "{}")
    except ValueError:
        return False


def _is_write_refusal(exc: sqlite3.DatabaseError) -> bool:
    """A refused write (full disk, read-only file or folder), not a damaged file."""
    text = str(exc).lower()
    return isinstance(exc, sqlite3.OperationalError) and any(
        s in text for s in ("disk is full", "readonly", "read-only", "unable to open", "i/o")
    )


def _row_problem(row: Mapping[str, Any]) -> str | None:
    """Why a run row cannot be decoded, or None."""
    for col in ("key", "status", "message", "inputs", "metrics", "dyno", "compensation"):
        v = row.get(col)
        if isinstance(v, str):
            try:
                v.encode("utf-8")
            except UnicodeEncodeError:
                return f"column {col} is not UTF-8 text"
        elif v is not None:
            return f"column {col} holds a {type(v).__name__}"
    if row.get("status") not in ("ok", "failed"):
        return "bad status"
    for col in ("inputs", "metrics", "dyno", "compensation"):
        try:
            json.loads(row[col]) if row.get(col) is not None else None
        except ValueError as exc:
            return f"column {col}: bad JSON ({exc})"
    return None


def _stored_row_problem(row: Mapping[str, Any]) -> str | None:
    """Why a stored run row cannot be used (its checksum, when it has one, then its
    decoding), or None."""
    if not isinstance(row.get("key"), str):
        return "bad key"
    if row.get("checksum") is not None:
        if row_checksum([row.get(c) for c in _CHECKED]) != row["checksum"]:
            return "row checksum mismatch"
    return _row_problem(row)


def _stored_blob_problem(row: Mapping[str, Any]) -> str | None:
    """Why a stored arrays row cannot be used (checksum, then unpacking), or None."""
    blob = row.get("npz")
    if not isinstance(blob, bytes | bytearray | memoryview):
        return "arrays blob is not a blob"
    if row.get("sha256") is not None and blob_checksum(blob) != row["sha256"]:
        return "arrays checksum mismatch"
    why = _blob_problem(blob)
    return None if why is None else f"arrays: {why}"


def _blob_problem(blob: Any) -> str | None:
    """Why an arrays blob cannot be unpacked, or None."""
    try:
        unpack_arrays(blob)
    except Exception as exc:  # any decoding failure is damage
        return f"{type(exc).__name__}: {exc}"
    return None


def _decode(row: Mapping[str, Any]) -> RunRecord:
    row = dict(row)
    for col in ("inputs", "metrics", "dyno", "compensation"):
        row[col] = json.loads(row[col]) if row[col] is not None else None
    return RunRecord(
        key=row["key"],
        status=row["status"],
        message=row["message"] or "",
        seed=row["seed"],
        inputs=row["inputs"] or {},
        metrics=row["metrics"] or {},
        dyno=row["dyno"] or [],
        compensation=row["compensation"],
        wall_s=row["wall_s"],
        worker=row["worker"],
        model_version=row["model_version"],
        created_at=row["created_at"],
    )


# ---- a store SQLite cannot read --------------------------------------------------------


@dataclass
class Salvage:
    """What :func:`salvage_store` did: where the damaged file went, the runs it copied and
    the rows it could not read."""

    moved_to: Path
    copied: int = 0
    lost: int = 0


def _readable_rows(con: sqlite3.Connection, table: str) -> Iterable[dict[str, Any]]:
    """Every row of ``table`` SQLite can still read, one rowid at a time when a scan fails."""
    con.row_factory = sqlite3.Row
    try:
        yield from (dict(r) for r in con.execute(f"SELECT * FROM {table}").fetchall())
        return
    except sqlite3.DatabaseError:
        pass
    try:
        top = int(con.execute(f"SELECT max(rowid) FROM {table}").fetchone()[0] or 0)
    except (sqlite3.DatabaseError, TypeError, ValueError):
        top = 100_000
    for rowid in range(1, min(top, 1_000_000) + 1):
        try:
            r = con.execute(f"SELECT * FROM {table} WHERE rowid=?", (rowid,)).fetchone()
        except sqlite3.DatabaseError:
            continue
        if r is not None:
            yield dict(r)


def _open_damaged(aside: Path, scratch: Path) -> sqlite3.Connection | None:
    """A read-only connection to a damaged store: the file as it is (with its WAL) when
    SQLite reads its schema, else a scratch copy cut to whole pages whose header's page
    count is the pages the file still has (a truncated file: the header names pages that
    are gone, and SQLite refuses every query). None when neither opens."""
    import shutil
    import struct

    def probe(con: sqlite3.Connection) -> sqlite3.Connection:
        con.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return con

    con = None
    try:
        con = _connect(f"file:{aside}?mode=ro", uri=True)
        return probe(con)
    except sqlite3.DatabaseError:
        if con is not None:
            con.close()
    try:
        shutil.copyfile(aside, scratch)
        with open(scratch, "r+b") as fh:
            head = fh.read(100)
            if len(head) < 100 or not head.startswith(b"SQLite format 3\x00"):
                return None
            size = struct.unpack(">H", head[16:18])[0]
            size = 65536 if size == 1 else size
            pages = os.path.getsize(scratch) // size
            fh.truncate(pages * size)
            fh.seek(28)
            fh.write(struct.pack(">I", pages))
        return probe(_connect(f"file:{scratch}?immutable=1", uri=True))
    except (OSError, sqlite3.DatabaseError, struct.error):
        return None


def salvage_store(path: str | Path) -> Salvage:
    """Move a store SQLite cannot read aside (never deleted: ``runs.sqlite.damaged-<time>``,
    its ``-wal``/``-shm`` with it) and start a new one with every run whose row and arrays
    can still be read and pass their checksums. The other runs are simulated again."""
    path = _resolve(path)
    aside = path.with_name(f"{path.name}.damaged-{time.strftime('%Y%m%d-%H%M%S')}")
    n = 1
    while aside.exists():
        n += 1
        aside = aside.with_name(f"{path.name}.damaged-{time.strftime('%Y%m%d-%H%M%S')}-{n}")
    try:
        for suffix in ("-wal", "-shm", ""):
            src = path.with_name(path.name + suffix)
            if src.exists():
                os.replace(src, aside.with_name(aside.name + suffix))
    except OSError as exc:
        raise StoreError(f"run store {path}: cannot move it aside ({exc})") from None
    report = Salvage(aside)
    runs: list[dict[str, Any]] = []
    blobs: dict[str, Any] = {}
    scratch = aside.with_name(f".{aside.name}.salvage")
    try:
        old = _open_damaged(aside, scratch)
        if old is not None:
            try:
                runs = list(_readable_rows(old, "runs"))
                blobs = {str(b.get("key")): b for b in _readable_rows(old, "arrays")}
            except sqlite3.DatabaseError:
                pass
            finally:
                old.close()
    finally:
        scratch.unlink(missing_ok=True)
    with RunStore(path) as new:
        for row in runs:
            key = row.get("key")
            blob = blobs.get(str(key), {})
            npz = blob.get("npz")
            good = _stored_row_problem(row) is None
            if good and blob:
                good = _stored_blob_problem(blob) is None
            elif good and row.get("status") == "ok" and _needs_arrays(row):
                good = False
            if not good:
                report.lost += 1
                continue
            values = [row.get(c) for c in _CHECKED]
            try:
                with new._tx():
                    new._con.execute(
                        f"INSERT OR IGNORE INTO runs ({', '.join(_CHECKED)}, checksum) "
                        "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                        (*values, row_checksum(values)),
                    )
                    if npz is not None:
                        new._con.execute(
                            "INSERT OR IGNORE INTO arrays (key, npz, sha256) VALUES (?,?,?)",
                            (key, npz, blob_checksum(npz)),
                        )
            except sqlite3.DatabaseError as exc:
                raise new._failure(exc, "copy the readable runs") from None
            report.copied += 1
        new.set_meta("repaired_from", str(aside.name))
    return report


def pid_label() -> str:
    """``host:pid`` of this process (who simulated a run)."""
    import socket

    return f"{socket.gethostname()}:{os.getpid()}"
