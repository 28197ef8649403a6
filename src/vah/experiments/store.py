"""The results store: one SQLite file per results directory (``DIR/results.sqlite``).

Tables
- ``repetitions``: one row per (N, category, rep, setting), the setting being the
  sweep's axes ``true_fraction`` (p), ``claims`` (K) and ``claim_every`` (T, 0 when
  K = 1; `vah.experiments.config.Setting`): the successful seed and
  attempt, t_H, |X|, draws and redraws by cause (JSON), an LLM operator's
  counters (JSON), status.
- ``runs``: one row per (N, category, rep, setting, method): condition, seed, t_H, |X|,
  every paper metric as a column, the LLM counters as columns, every numeric
  metric and counter as JSON, wall time and code version.
- ``sweeps``: every invocation's configuration (JSON), for the record.

Durability: a repetition and all its runs are written in ONE transaction
(``BEGIN IMMEDIATE`` ... ``COMMIT``) as soon as it finishes. SIGKILL at any
moment leaves either the whole repetition or none of it, so ``--resume``
re-runs exactly the missing repetitions. Primary keys on (N, category, rep, setting)
and (N, category, rep, setting, method) make a duplicate impossible; a repetition that
is already stored is skipped (runs are deterministic, so it is the same).
WAL journaling keeps commits cheap; it is safe against a killed process.

Schema 2 added the setting columns. A schema-1 store (one setting per directory, named
by its stored identity) is migrated in place when opened, in one transaction: its rows
get the setting of that identity (the paper's when it names none).
"""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from vah.errors import ExperimentError
from vah.experiments.worker import LLM_COLUMNS, METRIC_COLUMNS, RepResult

DB_NAME = "results.sqlite"
SCHEMA_VERSION = 2

# no declared type: values keep their Python type (int SOC, float coverage)
_METRIC_SQL = ", ".join(f'"{c}"' for c in (*METRIC_COLUMNS, *LLM_COLUMNS))

SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS sweeps (
    id INTEGER PRIMARY KEY AUTOINCREMENT, started REAL NOT NULL, config TEXT NOT NULL, \
code_version TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS repetitions (
    robots INTEGER NOT NULL, category TEXT NOT NULL, rep INTEGER NOT NULL,
    true_fraction REAL NOT NULL DEFAULT 0, claims INTEGER NOT NULL DEFAULT 1,
    claim_every INTEGER NOT NULL DEFAULT 0,
    status TEXT NOT NULL, seed INTEGER, attempt INTEGER NOT NULL, t_H INTEGER, claim_size INTEGER,
    draws INTEGER NOT NULL, redraws TEXT NOT NULL, operator_stats TEXT NOT NULL, error TEXT, \
wall REAL NOT NULL,
    code_version TEXT NOT NULL, finished REAL NOT NULL,
    PRIMARY KEY (robots, category, rep, true_fraction, claims, claim_every)
);
CREATE TABLE IF NOT EXISTS runs (
    robots INTEGER NOT NULL, category TEXT NOT NULL, rep INTEGER NOT NULL,
    true_fraction REAL NOT NULL DEFAULT 0, claims INTEGER NOT NULL DEFAULT 1,
    claim_every INTEGER NOT NULL DEFAULT 0, method TEXT NOT NULL,
    seed INTEGER, t_H INTEGER, claim_size INTEGER, status TEXT NOT NULL, error TEXT,
    {_METRIC_SQL},
    metrics TEXT NOT NULL, wall REAL NOT NULL, code_version TEXT NOT NULL,
    PRIMARY KEY (robots, category, rep, true_fraction, claims, claim_every, method),
    FOREIGN KEY (robots, category, rep, true_fraction, claims, claim_every)
        REFERENCES repetitions (robots, category, rep, true_fraction, claims, claim_every)
);
"""
#: The key columns of a repetition.
KEY = ("robots", "category", "rep", "true_fraction", "claims", "claim_every")
_KEY_WHERE = " AND ".join(f"{k}=?" for k in KEY)

#: Columns and metric keys that differ between two identical computations (timing, provenance).
VOLATILE: frozenset[str] = frozenset(
    {"wall", "finished", "code_version", "latency", "llm_latency_s"}
)


class ResultsStore:
    """An open results database; use as a context manager."""

    def __init__(self, directory: str | Path) -> None:
        self.dir = Path(directory)
        self.path = self.dir / DB_NAME
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            # isolation_level=None: we issue BEGIN/COMMIT ourselves, one transaction per repetition
            self.con = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            self.con.row_factory = sqlite3.Row
            self.con.execute("PRAGMA journal_mode=WAL")
            self.con.execute("PRAGMA synchronous=NORMAL")
            self.con.execute("PRAGMA foreign_keys=ON")
            self.con.execute(
                "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)"
            )
            v = self.meta("schema_version")
            if v is not None and int(v) == 1:
                self._migrate_v1()
            self.con.executescript(SCHEMA)
        except sqlite3.Error as err:
            raise ExperimentError(f"cannot open the results store {self.path}: {err}") from None
        v = self.meta("schema_version")
        if v is None:
            self.set_meta("schema_version", str(SCHEMA_VERSION))
        elif int(v) != SCHEMA_VERSION:
            raise ExperimentError(
                f"{self.path}: schema version {v}, this vah writes {SCHEMA_VERSION}"
            )

    def _migrate_v1(self) -> None:
        """Schema 1 -> 2: the tables rebuilt with the setting columns, the rows given the setting
        of the stored identity; one transaction, so a killed migration leaves schema 1."""
        from vah.experiments.config import identity_settings

        settings = identity_settings(self.meta_json("identity") or {})
        p, k, t = settings[0] if len(settings) == 1 else (0.0, 1, 0)
        cur = self.con.cursor()
        # outside the transaction: the old tables are renamed
        cur.execute("PRAGMA foreign_keys=OFF")
        try:
            cur.execute("BEGIN IMMEDIATE")
            cur.execute("ALTER TABLE runs RENAME TO runs_v1")
            cur.execute("ALTER TABLE repetitions RENAME TO repetitions_v1")
            for stmt in SCHEMA.split(";"):  # executescript would commit: one statement at a time
                if stmt.strip():
                    cur.execute(stmt)
            for table in ("repetitions", "runs"):
                cols = [r[1] for r in cur.execute(f"PRAGMA table_info({table}_v1)")]
                names = ", ".join(f'"{c}"' for c in cols)
                cur.execute(
                    f"INSERT INTO {table} ({names}, true_fraction, claims, claim_every) "
                    f"SELECT {names}, ?, ?, ? FROM {table}_v1",
                    (p, k, t),
                )
            cur.execute("DROP TABLE runs_v1")
            cur.execute("DROP TABLE repetitions_v1")
            cur.execute(
                "UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),)
            )
            cur.execute("COMMIT")
        except BaseException:
            if self.con.in_transaction:
                cur.execute("ROLLBACK")
            raise
        finally:
            cur.execute("PRAGMA foreign_keys=ON")

    @classmethod
    def exists(cls, directory: str | Path) -> bool:
        return (Path(directory) / DB_NAME).exists()

    def close(self) -> None:
        self.con.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # meta -------------------------------------------------------------
    def meta(self, key: str) -> str | None:
        r = self.con.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if r is None else r[0]

    def meta_json(self, key: str) -> dict[str, Any] | None:
        """``meta(key)`` decoded as a JSON object; a damaged store is one `ExperimentError`."""
        raw = self.meta(key)
        return None if raw is None else self._json(raw, f"meta '{key}'", dict)

    def _json(self, raw: Any, what: str, kind: type = dict) -> Any:
        try:
            value = json.loads(raw)
        except (TypeError, ValueError, RecursionError):
            value = None
        if not isinstance(value, kind):
            raise ExperimentError(
                f"{self.path}: {what} is not a JSON {kind.__name__}; the results store is damaged "
                "(use another --out)"
            )
        return value

    def set_meta(self, key: str, value: str) -> None:
        self.con.execute(
            "INSERT INTO meta (key, value) VALUES (?, ?) ON CONFLICT(key) DO UPDATE SET value = "
            "excluded.value",
            (key, value),
        )

    def record_sweep(self, config: dict[str, Any], code_version: str) -> None:
        self.con.execute(
            "INSERT INTO sweeps (started, config, code_version) VALUES (?, ?, ?)",
            (time.time(), json.dumps(config, sort_keys=True), code_version),
        )

    # writes -----------------------------------------------------------
    def add(self, r: RepResult, code_version: str) -> bool:
        """Store one finished repetition atomically; False when it was already stored."""
        cur = self.con.cursor()
        try:
            cur.execute("BEGIN IMMEDIATE")
            key = (r.robots, r.category, r.rep, *r.setting)
            if cur.execute(f"SELECT 1 FROM repetitions WHERE {_KEY_WHERE}", key).fetchone():
                have = {
                    row[0]
                    for row in cur.execute(f"SELECT method FROM runs WHERE {_KEY_WHERE}", key)
                }
                new = [row for row in r.runs if row["method"] not in have]
                if not new:
                    cur.execute("ROLLBACK")
                    return False
            else:
                new = list(r.runs)
                cur.execute(
                    "INSERT INTO repetitions (robots, category, rep, true_fraction, claims, "
                    "claim_every, status, seed, attempt, t_H, claim_size, draws, redraws, "
                    "operator_stats, error, wall, code_version, finished) VALUES "
                    "(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (
                        *key,
                        r.status,
                        r.seed,
                        r.attempt,
                        r.t_H,
                        r.claim_size,
                        r.draws,
                        json.dumps(r.redraws, sort_keys=True),
                        json.dumps(r.operator_stats, sort_keys=True),
                        r.error,
                        r.wall,
                        code_version,
                        time.time(),
                    ),
                )
            cols = [
                *KEY,
                "method",
                "seed",
                "t_H",
                "claim_size",
                "status",
                "error",
                *METRIC_COLUMNS,
                *LLM_COLUMNS,
                "metrics",
                "wall",
                "code_version",
            ]
            sql = (
                f"INSERT INTO runs ({', '.join(chr(34) + c + chr(34) for c in cols)}) VALUES "
                f"({', '.join('?' * len(cols))})"
            )
            for row in new:
                cur.execute(
                    sql,
                    (
                        *key,
                        row["method"],
                        r.seed,
                        r.t_H,
                        r.claim_size,
                        row["status"],
                        row["error"],
                        *(row.get(k) for k in (*METRIC_COLUMNS, *LLM_COLUMNS)),
                        json.dumps(row["metrics"], sort_keys=True),
                        row["wall"],
                        code_version,
                    ),
                )
            cur.execute("COMMIT")
            return True
        except BaseException:
            # KeyboardInterrupt included: never leave a half-written repetition behind
            if self.con.in_transaction:
                cur.execute("ROLLBACK")
            raise

    # reads ------------------------------------------------------------
    def done(self) -> dict[tuple[int, str, int, float, int, int], set[str]]:
        """(N, category, rep, p, K, T) -> methods stored; a failed repetition maps to {'*'} (nothing
        left to run)."""
        out: dict[tuple[int, str, int, float, int, int], set[str]] = {}
        keys = ", ".join(KEY)
        for row in self.con.execute(f"SELECT {keys}, status FROM repetitions"):
            out[tuple(row[:6])] = {"*"} if row[6] != "ok" else set()
        for row in self.con.execute(f"SELECT {keys}, method FROM runs"):
            out.setdefault(tuple(row[:6]), set()).add(row[6])
        return out

    def runs(self) -> list[dict[str, Any]]:
        """Every run row, sorted (N, category, rep, setting, method), metrics JSON decoded."""
        rows = []
        for row in self.con.execute(
            "SELECT * FROM runs ORDER BY robots, category, rep, true_fraction, claims, "
            "claim_every, method"
        ):
            d = dict(row)
            d["metrics"] = self._json(d["metrics"], "a run's metrics")
            rows.append(d)
        return rows

    def repetitions(self) -> list[dict[str, Any]]:
        """Every repetition row, sorted, redraws JSON decoded."""
        rows = []
        for row in self.con.execute(
            "SELECT * FROM repetitions ORDER BY robots, category, rep, true_fraction, "
            "claims, claim_every"
        ):
            d = dict(row)
            d["redraws"] = self._json(d["redraws"], "a repetition's redraws")
            d["operator_stats"] = self._json(d["operator_stats"], "a repetition's operator stats")
            rows.append(d)
        return rows

    def count(self, table: str) -> int:
        if table not in ("runs", "repetitions", "sweeps"):
            raise ValueError(table)
        return int(self.con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])


def stable(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the volatile columns (nor volatile keys inside JSON columns), for comparing
    sweeps."""

    def strip(v: Any) -> Any:
        return {k: x for k, x in v.items() if k not in VOLATILE} if isinstance(v, dict) else v

    return [{k: strip(v) for k, v in r.items() if k not in VOLATILE} for r in rows]
