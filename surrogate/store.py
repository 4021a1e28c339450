"""SQLite store of physics runs: one row per run, written in one transaction.

The store is the DOE's memory: a run is keyed by the hash of its inputs, its
road seed and the physics model version, so re-requesting a stored run costs
nothing and an interrupted DOE (even killed with SIGKILL) resumes where it
stopped — SQLite's write-ahead log makes each committed run durable and an
uncommitted one invisible, so no row is lost, duplicated or half-written.
Several processes may write the same store (SQLite serialises the writers).
A store made by another model version, a read-only file (by its permission
bits) or a file that is not a run store is refused with a clear error and
left untouched.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
import os
import sqlite3
import stat
from pathlib import Path

from physics.errors import InputError

__all__ = ["RunStore", "run_key", "SCHEMA_VERSION"]

log = logging.getLogger(__name__)

SCHEMA_VERSION = "1"

_SCHEMA = """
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
);
"""


def run_key(inputs: dict, seed: int, model_version: str) -> str:
    """Hash of a run's inputs (rounded to 12 significant digits), seed and model version."""
    canon = {k: (float(f"{v:.12g}") if isinstance(v, float) else v) for k, v in inputs.items()}
    text = json.dumps({"i": canon, "s": int(seed), "v": model_version}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


class RunStore:
    """A run store file.

    Parameters
    ----------
    path : the SQLite file (created if missing, unless read-only).
    model_version : the version this session writes; a store holding another is refused.
    readonly : open for reading only; default: read-only when the file's owner-write
        permission bit is clear (checked even for root).
    """

    def __init__(
        self, path: str | Path, model_version: str | None = None, *, readonly: bool | None = None
    ):
        self.path = Path(path)
        exists = self.path.exists()
        if readonly is None:
            readonly = exists and not (stat.S_IMODE(os.stat(self.path).st_mode) & stat.S_IWUSR)
        self.readonly = bool(readonly)
        if not exists and self.readonly:
            raise InputError(f"run store {str(self.path)!r} does not exist")
        if exists and self.path.is_dir():
            raise InputError(f"run store {str(self.path)!r} is a directory")
        uri = f"file:{self.path}?mode={'ro' if self.readonly else 'rwc'}"
        try:
            self._con = sqlite3.connect(uri, uri=True, timeout=60.0, isolation_level=None)
            if not self.readonly:
                self._con.execute("PRAGMA journal_mode=WAL")
                self._con.execute("PRAGMA synchronous=NORMAL")
            self._check_or_create(exists)
        except sqlite3.DatabaseError as e:
            raise InputError(
                f"{str(self.path)!r} is not a BridgeLife run store ({e}); it was left untouched"
            ) from None
        stored = self.meta("model_version")
        if model_version is not None:
            if stored is None:
                self._set_meta("model_version", model_version)
            elif stored != model_version:
                raise InputError(
                    f"run store {str(self.path)!r} holds runs of physics model version {stored}, "
                    f"but this code and scenario are version {model_version}; results of "
                    f"different models must not mix: use a new --store"
                )
        self.model_version = model_version or stored

    def _check_or_create(self, exists: bool) -> None:
        tables = {
            r[0] for r in self._con.execute("SELECT name FROM sqlite_master WHERE type='table'")
        }
        if exists and tables and not {"meta", "runs"} <= tables:
            raise sqlite3.DatabaseError(f"unexpected tables {sorted(tables)}")
        if {"meta", "runs"} <= tables:
            v = self._con.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
            if v is None or v[0] != SCHEMA_VERSION:
                raise sqlite3.DatabaseError(f"schema {v and v[0]!r}, expected {SCHEMA_VERSION}")
            return
        if self.readonly:
            raise sqlite3.DatabaseError("empty file opened read-only")
        with self._tx():
            for stmt in _SCHEMA.strip().split(";"):
                if stmt.strip():
                    self._con.execute(stmt)
            self._con.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,))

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

    def meta(self, key: str) -> str | None:
        r = self._con.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return None if r is None else r[0]

    def _set_meta(self, key: str, value: str) -> None:
        self._writable()
        with self._tx():
            self._con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))

    def close(self) -> None:
        self._con.close()

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- runs ------------------------------------------------------------------------------
    def done_keys(self) -> set[str]:
        """Keys of the successful runs."""
        return {r[0] for r in self._con.execute("SELECT key FROM runs WHERE status='ok'")}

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
    ) -> None:
        """Write one run in one transaction; an existing successful run is never replaced."""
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

    def counts(self) -> dict[str, int]:
        out = {"ok": 0, "failed": 0}
        for status, n in self._con.execute("SELECT status, COUNT(*) FROM runs GROUP BY status"):
            out[status] = n
        return out

    def to_frame(self, *, include_failed: bool = False):
        """All runs as a pandas DataFrame: inputs and outputs expanded into columns."""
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
        return pd.DataFrame(rows)

    def export_parquet(self, path: str | Path) -> int:
        """Write the successful runs to a parquet file; returns the row count."""
        df = self.to_frame()
        tmp = Path(str(path) + ".tmp")
        df.to_parquet(tmp, index=False)
        os.replace(tmp, path)
        return len(df)
