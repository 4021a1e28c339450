"""SQLite store of physics runs: one row per run, written in one transaction.

The store is the DOE's memory: a run is keyed by the hash of its inputs, its
road seed and the physics model version, so re-requesting a stored run costs
nothing and an interrupted DOE (even killed with SIGKILL) resumes where it
stopped — SQLite's write-ahead log makes each committed run durable and an
uncommitted one invisible, so no row is lost, duplicated or half-written.

Several processes may write the same store (SQLite serialises the writers).
So that two DOEs on one store do not both compute every run, a DOE *claims*
the runs of a chunk (table ``claims``: run key, owner, expiry) in one
transaction before computing them; others skip claimed runs and wait for them.
A claim lapses when it expires (the owner renews its claims while it works)
or at once when its owner was a process on this host that no longer exists,
so the claims of a killed DOE never block another.

A new store appears atomically (built beside the target, then hard-linked into
place). An existing file is first opened read-only and checked: a file that is
not a run store (another SQLite database, a damaged file), one made by another
model version, or a read-only file (by its permission bits) is refused with a
one-line :class:`~physics.errors.InputError` and left byte-for-byte untouched.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import json
import logging
import os
import secrets
import socket
import sqlite3
import stat
import sys
import time
from pathlib import Path

from physics.errors import InputError

__all__ = ["RunStore", "run_key", "new_owner", "SCHEMA_VERSION", "temporary_beside"]

log = logging.getLogger(__name__)

SCHEMA_VERSION = "1"

_TABLES = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    model_version TEXT NOT NULL,
    point_id INTEGER,
    replicate INTEGER,
    seed INTEGER NOT NULL,
    inputs TEXT NOT NULL,
    outputs TEXT,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error TEXT,
    wall_time_s REAL,
    created_utc TEXT NOT NULL
)
"""
_CLAIMS = """CREATE TABLE IF NOT EXISTS claims (
    key TEXT PRIMARY KEY, owner TEXT NOT NULL, expires_unix REAL NOT NULL)"""


def temporary_beside(path: Path) -> Path:
    """A temporary file name in ``path``'s folder that no one else's file can have
    (``.<name>.<pid>.<random>.tmp``): written there, then renamed over ``path``."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def run_key(inputs: dict, seed: int, model_version: str) -> str:
    """Hash of a run's inputs (rounded to 12 significant digits), seed and model version."""
    canon = {k: (float(f"{v:.12g}") if isinstance(v, float) else v) for k, v in inputs.items()}
    text = json.dumps({"i": canon, "s": int(seed), "v": model_version}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def new_owner() -> str:
    """A claim owner id for this process: ``host:pid:random``."""
    return f"{socket.gethostname()}:{os.getpid()}:{secrets.token_hex(4)}"


def _owner_gone(owner: str) -> bool:
    """Whether ``owner`` was a process on this host that no longer exists."""
    host, _, rest = owner.partition(":")
    pid = rest.partition(":")[0]
    if host != socket.gethostname() or not pid.isdigit() or sys.platform == "win32":
        return False  # another host (or no safe probe): only expiry frees its claims
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except OSError:  # e.g. PermissionError: the pid exists
        return False
    return False


def _sqlite_errors(fn):
    """Turn SQLite errors of a store method into one-line :class:`InputError`."""

    @functools.wraps(fn)
    def wrapper(self, *args, **kw):
        try:
            return fn(self, *args, **kw)
        except sqlite3.DatabaseError as e:
            raise InputError(f"run store {str(self.path)!r} cannot be used: {e}") from None

    return wrapper


class RunStore:
    """A run store file.

    Parameters
    ----------
    path : the SQLite file (created if missing, unless read-only).
    model_version : the version this session writes; a store holding another is refused.
    readonly : open for reading only; default: read-only when the file's owner-write
        permission bit is clear (checked even for root).

    Raises
    ------
    InputError
        The directory does not exist, the path is a directory, the file is not a run
        store or is damaged, or it holds runs of another model version.
    """

    def __init__(
        self, path: str | Path, model_version: str | None = None, *, readonly: bool | None = None
    ):
        self.path = Path(path)
        self._con = None
        exists = self.path.exists()
        if exists and self.path.is_dir():
            raise InputError(f"run store {str(self.path)!r} is a directory")
        if readonly is None:
            readonly = exists and not (stat.S_IMODE(os.stat(self.path).st_mode) & stat.S_IWUSR)
        self.readonly = bool(readonly)
        if not exists:
            if self.readonly:
                raise InputError(f"run store {str(self.path)!r} does not exist")
            parent = self.path.absolute().parent
            if not parent.is_dir():
                raise InputError(
                    f"directory {str(parent)!r} of run store {str(self.path)!r} does not exist"
                )
            self._create()
        elif self.path.stat().st_size > 0:
            self._check_readonly()
        try:
            self._con = self._connect("ro" if self.readonly else "rw")
            if not self.readonly:
                with self._tx():  # an empty (0-byte) file becomes a store; else a no-op
                    for stmt in (*_TABLES.strip().split(";"), _CLAIMS):
                        self._con.execute(stmt)
                    self._con.execute(
                        "INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,)
                    )
                self._con.execute("PRAGMA journal_mode=WAL")
                self._con.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.DatabaseError as e:
            self.close()
            raise InputError(f"run store {str(self.path)!r} cannot be opened: {e}") from None
        stored = self.meta("model_version")
        if model_version is not None:
            if stored is None:
                self._set_meta("model_version", model_version)
            elif stored != model_version:
                self.close()
                raise InputError(
                    f"run store {str(self.path)!r} holds runs of physics model version {stored}, "
                    f"but this code and scenario are version {model_version}; results of "
                    f"different models must not mix: use a new --store"
                )
        self.model_version = model_version or stored

    # -- opening -----------------------------------------------------------------------------
    def _connect(self, mode: str) -> sqlite3.Connection:
        return sqlite3.connect(
            f"file:{self.path}?mode={mode}", uri=True, timeout=60.0, isolation_level=None
        )

    def _check_readonly(self) -> None:
        """Refuse a file that is not a run store of this schema, touching nothing."""
        con = None
        try:
            con = self._connect("ro")
            tables = {
                r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            if not {"meta", "runs"} <= tables:
                raise sqlite3.DatabaseError(f"it has tables {sorted(tables)}, not meta and runs")
            v = con.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
            if v is None or v[0] != SCHEMA_VERSION:
                raise sqlite3.DatabaseError(f"schema {v and v[0]!r}, expected {SCHEMA_VERSION}")
            bad = con.execute("PRAGMA quick_check(1)").fetchone()[0]
            if bad != "ok":
                raise sqlite3.DatabaseError("damaged: " + " ".join(bad.split()))
        except sqlite3.DatabaseError as e:
            raise InputError(
                f"{str(self.path)!r} is not a BridgeLife run store ({e}); it was left untouched"
            ) from None
        finally:
            if con is not None:
                con.close()

    def _create(self) -> None:
        """Build an empty store beside ``path`` and link it into place (atomic, no overwrite)."""
        tmp = temporary_beside(self.path)
        try:
            con = sqlite3.connect(tmp, isolation_level=None)
            try:
                con.execute("BEGIN IMMEDIATE")
                for stmt in (*_TABLES.strip().split(";"), _CLAIMS):
                    con.execute(stmt)
                con.execute("INSERT INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,))
                con.execute("COMMIT")
                con.execute("PRAGMA journal_mode=WAL")
            finally:
                con.close()
            try:
                os.link(tmp, self.path)
            except FileExistsError:
                pass  # another process made it first: use theirs
            except OSError:  # a file system without hard links
                if not self.path.exists():
                    os.replace(tmp, self.path)
        except OSError as e:
            raise InputError(f"cannot create run store {str(self.path)!r}: {e.strerror}") from None
        except sqlite3.DatabaseError as e:
            raise InputError(f"cannot create run store {str(self.path)!r}: {e}") from None
        finally:
            for p in (tmp, Path(f"{tmp}-wal"), Path(f"{tmp}-shm")):
                p.unlink(missing_ok=True)

    class _Tx:
        def __init__(self, con):
            self.con = con

        def __enter__(self):
            self.con.execute("BEGIN IMMEDIATE")

        def __exit__(self, et, ev, tb):
            self.con.execute("COMMIT" if et is None else "ROLLBACK")

    def _tx(self):
        return RunStore._Tx(self._con)

    def _writable(self) -> None:
        if self.readonly:
            raise InputError(f"run store {str(self.path)!r} is read-only")

    @_sqlite_errors
    def meta(self, key: str) -> str | None:
        r = self._con.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return None if r is None else r[0]

    @_sqlite_errors
    def _set_meta(self, key: str, value: str) -> None:
        self._writable()
        with self._tx():
            self._con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))

    def close(self) -> None:
        if self._con is not None:
            self._con.close()
            self._con = None
            if self.readonly:
                self._tidy_wal()

    def _tidy_wal(self) -> None:
        """Remove the -wal / -shm files a read-only connection leaves behind.

        SQLite deletes them when the last connection closes, but only a connection that
        may write can; so a read-only open (``doe status``, ``train``) of a store that
        nobody else has open would leave them. A brief writable connection, when the
        file and its folder are writable, closes the store as a writer would: it
        checkpoints (the same rows, moved into the main file) and removes them; with
        another connection still open it changes nothing."""
        if not Path(f"{self.path}-wal").exists():
            return
        mode = stat.S_IMODE(os.stat(self.path).st_mode)
        if not (mode & stat.S_IWUSR) or not os.access(self.path.parent, os.W_OK):
            return  # read-only by its permission bits (as the store reads them, even as root)
        try:
            con = self._connect("rw")
            try:
                con.execute("SELECT count(*) FROM meta").fetchone()
            finally:
                con.close()
        except sqlite3.Error:
            pass  # locked or gone: leaving the files is harmless

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @_sqlite_errors
    def integrity_check(self) -> str:
        """SQLite's full ``integrity_check``: ``"ok"`` or the first problem found."""
        return self._con.execute("PRAGMA integrity_check(1)").fetchone()[0]

    # -- runs ------------------------------------------------------------------------------
    @_sqlite_errors
    def done_keys(self) -> set[str]:
        """Keys of the successful runs."""
        return {r[0] for r in self._con.execute("SELECT key FROM runs WHERE status='ok'")}

    @_sqlite_errors
    def put(
        self,
        key: str,
        *,
        inputs: dict,
        seed: int,
        outputs: dict | None,
        status: str = "ok",
        error: str | None = None,
        wall_time_s: float | None = None,
        point_id: int | None = None,
        replicate: int | None = None,
        owner: str | None = None,
    ) -> None:
        """Write one run in one transaction; an existing successful run is never replaced.

        ``owner``: the claim owner that computed it; its claim on ``key`` is released in
        the same transaction.
        """
        self._writable()
        if status not in ("ok", "failed"):
            raise InputError(f"status must be 'ok' or 'failed', got {status!r}")
        now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        with self._tx():
            self._con.execute(
                """INSERT INTO runs (key, model_version, point_id, replicate, seed, inputs,
                       outputs, status, error, wall_time_s, created_utc)
                   VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)
                   ON CONFLICT(key) DO UPDATE SET outputs=excluded.outputs,
                       status=excluded.status, error=excluded.error,
                       wall_time_s=excluded.wall_time_s, created_utc=excluded.created_utc
                   WHERE runs.status != 'ok'""",
                (
                    key,
                    self.model_version,
                    point_id,
                    replicate,
                    int(seed),
                    json.dumps(inputs, sort_keys=True),
                    None if outputs is None else json.dumps(outputs, sort_keys=True),
                    status,
                    error,
                    wall_time_s,
                    now,
                ),
            )
            if owner is not None:
                self._con.execute("DELETE FROM claims WHERE key=? AND owner=?", (key, owner))

    @_sqlite_errors
    def counts(self) -> dict[str, int]:
        out = {"ok": 0, "failed": 0}
        for status, n in self._con.execute("SELECT status, COUNT(*) FROM runs GROUP BY status"):
            out[status] = n
        return out

    @_sqlite_errors
    def n_antithetic(self) -> int:
        """Stored antithetic partner runs (``"antithetic": 1`` in their inputs), any status."""
        q = "SELECT COUNT(*) FROM runs WHERE json_extract(inputs, '$.antithetic') = 1"
        return int(self._con.execute(q).fetchone()[0])

    @_sqlite_errors
    def status_of(self, keys) -> dict[str, tuple[str, str | None]]:
        """``key -> (status, error)`` of the stored runs among ``keys``."""
        out = {}
        keys = list(keys)
        for i in range(0, len(keys), 500):
            part = keys[i : i + 500]
            q = f"SELECT key, status, error FROM runs WHERE key IN ({','.join('?' * len(part))})"
            for k, s, e in self._con.execute(q, part):
                out[k] = (s, e)
        return out

    # -- claims ----------------------------------------------------------------------------
    @_sqlite_errors
    def claim(
        self, keys, owner: str, lease_s: float, *, retry_failed: bool = True
    ) -> dict[str, str]:
        """Claim runs to compute, in one transaction.

        Returns ``key -> state``: ``"mine"`` (claimed by ``owner`` now, until
        ``lease_s`` seconds from now), ``"ok"`` (already stored as successful),
        ``"busy"`` (claimed by another live owner) or, when ``retry_failed`` is
        false, ``"failed"`` (stored as failed and claimed by nobody: its last
        owner finished it).
        """
        self._writable()
        now = time.time()
        out: dict[str, str] = {}
        with self._tx():
            for k in keys:
                r = self._con.execute("SELECT status FROM runs WHERE key=?", (k,)).fetchone()
                if r is not None and r[0] == "ok":
                    out[k] = "ok"
                    continue
                c = self._con.execute(
                    "SELECT owner, expires_unix FROM claims WHERE key=?", (k,)
                ).fetchone()
                if c is None and r is not None and not retry_failed:
                    out[k] = "failed"
                    continue
                if c is not None and c[0] != owner and c[1] > now and not _owner_gone(c[0]):
                    out[k] = "busy"
                    continue
                self._con.execute(
                    "INSERT OR REPLACE INTO claims VALUES (?, ?, ?)", (k, owner, now + lease_s)
                )
                out[k] = "mine"
        return out

    @_sqlite_errors
    def renew(self, owner: str, lease_s: float) -> None:
        """Extend every claim of ``owner`` to ``lease_s`` seconds from now."""
        with self._tx():
            self._con.execute(
                "UPDATE claims SET expires_unix=? WHERE owner=?", (time.time() + lease_s, owner)
            )

    @_sqlite_errors
    def release(self, owner: str) -> None:
        """Drop every claim of ``owner``."""
        with self._tx():
            self._con.execute("DELETE FROM claims WHERE owner=?", (owner,))

    @_sqlite_errors
    def claims(self) -> list[tuple[str, str, float]]:
        """The current claims: ``(key, owner, expires_unix)``."""
        try:
            return list(self._con.execute("SELECT key, owner, expires_unix FROM claims"))
        except sqlite3.OperationalError:  # a store that no writer has opened since claims
            return []

    # -- export ----------------------------------------------------------------------------
    @_sqlite_errors
    def to_frame(self, *, include_failed: bool = False):
        """All runs as a pandas DataFrame: inputs and outputs expanded into columns.

        When any run is an antithetic partner (``"antithetic": 1`` in its inputs), the
        frame has an int column ``antithetic``: 1 for those, 0 for the others."""
        import pandas as pd

        q = (
            "SELECT key, point_id, replicate, seed, inputs, outputs, status, error, wall_time_s, "
            "model_version, created_utc FROM runs"
        )
        if not include_failed:
            q += " WHERE status='ok'"
        rows = []
        for key, pid, rep, seed, inp, out, st, err, wt, mv, created in self._con.execute(
            q + " ORDER BY point_id, replicate, key"
        ):
            rows.append(
                {
                    "key": key,
                    "point_id": pid,
                    "replicate": rep,
                    "seed": seed,
                    **json.loads(inp),
                    **(json.loads(out) if out else {}),
                    "status": st,
                    "error": err,
                    "wall_time_s": wt,
                    "model_version": mv,
                    "created_utc": created,
                }
            )
        df = pd.DataFrame(rows)
        if "antithetic" in df:
            df["antithetic"] = df["antithetic"].fillna(0).astype(int)
        return df

    def export_parquet(self, path: str | Path) -> int:
        """Write the successful runs to a parquet file; returns the row count."""
        df = self.to_frame()
        tmp = temporary_beside(Path(path))
        try:
            df.to_parquet(tmp, index=False)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        return len(df)
