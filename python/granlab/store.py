"""The granlab store read directly: the same DataFrames as the server's, from the
SQLite file, with no server.

    import granlab.store
    with granlab.store.open("granlab.db") as db:
        df = db.table("mohr", sweep=3)          # = client.sweep(3).table("mohr")
        st = db.states(sweep=3)                 # = client.sweep(3).states()
        s = db.summary()                        # v_job_summary: one row per job

The file is opened read-only (``mode=ro``, ``PRAGMA query_only``), so a
running server may keep writing: SQLite's WAL gives every query a consistent
snapshot. Reading a WAL database needs its ``-shm`` file, which SQLite makes
next to the database if it is missing: the directory must then be writable
(or a server must be running on it). The reader sees every user's sweeps: it
has the file. Tables and their columns are those of ``granlab table ...
--format csv`` (the server's ``server/tables.cc`` and ``Store::raw_rows``,
repeated here in SQL and Python); ``summary()`` and ``states_view()`` return
the views ``v_job_summary`` and ``v_states`` as they are.
"""

from __future__ import annotations

import builtins
import json
import math
import numbers
import os
import sqlite3
import urllib.parse
from typing import Optional

import pandas as pd

from . import _tables
from ._closeable import Closeable
from .errors import UsageError
from .records import Histograms, Snapshot, parse_row, pick_snapshot

__all__ = ["open", "Store", "KNOWN_SCHEMA_VERSION"]

# The newest schema this reader knows (server/schema.cc); a newer file is read
# as far as its tables and views are unchanged.
KNOWN_SCHEMA_VERSION = 8

# The anisotropies joined v_job_summary at schema version 8; before it they
# are NULL, as the server's own table shows them for rows stored earlier.
_SUMMARY_SQL = (
    "SELECT job_id, status, mu, polydispersity, angularity, rotation, seed, mu_m, cohesion_mpa, k_final_mpa, "
    "alpha, coordination, porosity, entropy, limit_cycle, {anisotropies} FROM v_job_summary WHERE {where} "
    "ORDER BY job_id")
# The CLI's tables, one definition in the store (server/schema.cc, version 5).
_STATES_SQL = "SELECT * FROM v_state_table WHERE {where} ORDER BY job_id, idx"
_CYCLES_SQL = "SELECT * FROM v_cycle_table WHERE {where} ORDER BY job_id, cycle"
_SWEEPS_SQL = (
    "SELECT s.id, s.name, u.name, COUNT(sj.job_id), "
    "COALESCE(SUM(j.status = 'queued'), 0), COALESCE(SUM(j.status = 'running'), 0), "
    "COALESCE(SUM(j.status = 'done'), 0), COALESCE(SUM(j.status = 'failed'), 0), "
    "COALESCE(SUM(j.status = 'cancelled'), 0), s.created_at "
    "FROM sweeps s JOIN users u ON u.id = s.owner_id "
    "LEFT JOIN sweep_jobs sj ON sj.sweep_id = s.id LEFT JOIN jobs j ON j.id = sj.job_id "
    "GROUP BY s.id ORDER BY s.id")

# mohr lists the Mohr quantities first, bulk the bulk ones (server/tables.cc).
_MOHR_FIRST = ["mu_m", "cohesion_mpa", "k_final_mpa", "alpha", "coordination", "porosity", "entropy", "limit_cycle",
               "a_c", "a_n", "a_t"]
_BULK_FIRST = ["k_final_mpa", "alpha", "mu_m", "cohesion_mpa", "coordination", "porosity", "entropy", "limit_cycle",
               "a_c", "a_n", "a_t"]


def open(path) -> "Store":  # noqa: A001 - the documented name
    """Opens a granlab store (the server's ``--db`` file) read-only."""
    return Store(path)


class _Stat:
    """Mean and sample standard deviation, computed as the server does."""

    __slots__ = ("sum", "sum2", "n")

    def __init__(self):
        self.sum, self.sum2, self.n = 0.0, 0.0, 0

    def add(self, v) -> None:
        if v is None:
            return
        self.sum += v
        self.sum2 += v * v
        self.n += 1

    def mean(self):
        return self.sum / self.n if self.n else None

    def std(self):
        if self.n < 2:
            return None
        m = self.sum / self.n
        return math.sqrt(max(0.0, (self.sum2 - self.n * m * m) / (self.n - 1)))


class Store(Closeable):
    """A read-only view of one granlab SQLite store. Use ``granlab.store.open(path)``."""

    def __init__(self, path):
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise FileNotFoundError(f"no granlab store at '{self.path}'")
        uri = "file:" + urllib.parse.quote(os.path.abspath(self.path)) + "?mode=ro"
        try:
            self._db = sqlite3.connect(uri, uri=True, check_same_thread=False, timeout=5.0)
            self._db.execute("PRAGMA query_only = 1")
            names = {r[0] for r in self._db.execute("SELECT name FROM sqlite_master")}
        except sqlite3.Error as e:
            raise UsageError(f"'{self.path}' cannot be read as a granlab store: {e}") from None
        if not {"schema_version", "jobs", "sweeps", "v_job_summary", "v_states"} <= names:
            self._db.close()
            raise UsageError(f"'{self.path}' is not a granlab store (no schema_version, jobs, sweeps, views)")
        self.schema_version = self._db.execute("SELECT MAX(version) FROM schema_version").fetchone()[0]
        if not {"v_state_table", "v_cycle_table"} <= names:
            self._db.close()
            raise UsageError(f"'{self.path}' has schema version {self.schema_version}, older than this reader's "
                             f"{KNOWN_SCHEMA_VERSION}: start granlab-server on it once (it migrates the file, "
                             "keeping every row), then read it")

    def __repr__(self) -> str:
        return f"<granlab.store.Store {self.path!r} schema {self.schema_version}>"

    def close(self) -> None:
        self._db.close()


    # ------------------------------------------------------------ helpers

    def _rows(self, sql: str, params=()):
        cur = self._db.execute(sql, params)
        return [d[0] for d in cur.description], cur.fetchall()

    @staticmethod
    def _where(prefix: str, sweep, job, what: str):
        def id_of(x, name):
            x = getattr(x, "id", x)
            if isinstance(x, bool) or not isinstance(x, numbers.Integral) or x < 1:
                raise UsageError(f"{name}: {x!r} is not an ID (a positive integer)")
            return x

        if (sweep is None) == (job is None):
            raise UsageError(f"{what}: give sweep= or job= (one of them)")
        if sweep is not None:
            return (f"{prefix}job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)",
                    (int(id_of(sweep, "sweep")),))
        return f"{prefix}job_id = ?", (int(id_of(job, "job")),)

    # ------------------------------------------------------------ the server's tables

    def sweeps(self) -> pd.DataFrame:
        """Every sweep: the columns of ``granlab list --format csv``."""
        cols, rows = self._rows(_SWEEPS_SQL)
        return _tables.frame(["id", "name", "owner", "jobs", "queued", "running", "done", "failed", "cancelled",
                              "created"], rows)

    def table(self, kind: str, sweep=None, job=None) -> pd.DataFrame:
        """``"mohr"`` / ``"bulk"`` (per sweep), ``"cycles"`` / ``"states"`` (per sweep or
        job): the same DataFrame as the client's ``table()``."""
        if kind in ("cycles", "states"):
            return self.cycles(sweep, job) if kind == "cycles" else self.states(sweep, job)
        if kind not in ("mohr", "bulk"):
            raise UsageError(f"table: {kind!r} is not one of mohr, bulk, cycles, states")
        if job is not None:
            raise UsageError(f"job: the {kind} table is per sweep; give sweep=")
        if sweep is None:
            raise UsageError(f"table {kind}: sweep= is required")
        where, params = self._where("", sweep, None, kind)
        anisotropies = "a_c, a_n, a_t" if self.schema_version >= 8 else "NULL, NULL, NULL"
        _, rows = self._rows(_SUMMARY_SQL.format(where=where, anisotropies=anisotropies), params)
        qs = _MOHR_FIRST if kind == "mohr" else _BULK_FIRST
        index = {q: 7 + k for k, q in enumerate(_MOHR_FIRST)}  # column of q in _SUMMARY_SQL
        points = {}
        for r in rows:
            key = (r[2], r[3], r[4], bool(r[5]))
            p = points.setdefault(key, {"total": 0, "done": 0, "stats": [_Stat() for _ in qs]})
            p["total"] += 1
            if r[1] != "done":
                continue  # running jobs' numbers are not final
            p["done"] += 1
            for st, q in zip(p["stats"], qs):
                v = r[index[q]]
                st.add(None if v is None else float(v))
        columns = ["mu", "polydispersity", "angularity", "rotation", "jobs_done", "jobs_total"]
        for q in qs:
            columns += [q + "_mean", q + "_std"]
        out = []
        for key in sorted(points):
            p = points[key]
            row = [key[0], key[1], key[2], key[3], p["done"], p["total"]]
            for st in p["stats"]:
                row += [st.mean(), st.std()]
            out.append(row)
        return _tables.frame(columns, out)

    def cycles(self, sweep=None, job=None) -> pd.DataFrame:
        """Cycle rows of a sweep or job (``granlab table cycles``)."""
        where, params = self._where("", sweep, job, "cycles")
        cols, rows = self._rows(_CYCLES_SQL.format(where=where), params)
        return _tables.frame(cols, rows)

    def states(self, sweep=None, job=None) -> pd.DataFrame:
        """State rows of a sweep or job (``granlab table states``)."""
        where, params = self._where("", sweep, job, "states")
        cols, rows = self._rows(_STATES_SQL.format(where=where), params)
        return _tables.frame(cols, rows)

    # ------------------------------------------------------------ the views, and rows

    def summary(self, sweep=None) -> pd.DataFrame:
        """``v_job_summary``: one row per job (of ``sweep``, or all), its parameters and
        the limit (or last) cycle's results."""
        sql = "SELECT * FROM v_job_summary"
        params = ()
        if sweep is not None:
            sql += " WHERE job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)"
            params = (int(getattr(sweep, "id", sweep)),)
        cols, rows = self._rows(sql + " ORDER BY job_id", params)
        return _tables.frame(cols, rows)

    def states_view(self, sweep=None, job=None, with_json: bool = False) -> pd.DataFrame:
        """``v_states``: every stored state with its job's parameters (``json``, the
        full row, only with ``with_json=True``)."""
        where, params = self._where("", sweep, job, "states_view")
        cols, _ = self._rows("SELECT * FROM v_states LIMIT 0")
        if not with_json:
            cols = [c for c in cols if c != "json"]
        sql = f"SELECT {', '.join(cols)} FROM v_states WHERE {where} ORDER BY job_id, idx"
        cols, rows = self._rows(sql, params)
        return _tables.frame(cols, rows)

    def sql(self, query: str, params=()) -> pd.DataFrame:
        """Any read-only query, as a DataFrame (types as SQLite gives them)."""
        return pd.read_sql_query(query, self._db, params=params)

    def rows(self, job, kind: str, index: int = -1) -> builtins.list:
        """The JSON rows of a job as the worker reported them: "state", "cycle",
        "snapshot" or "job" (as ``Job.rows`` on the client)."""
        jid = int(getattr(job, "id", job))
        table, key = {"state": ("states", "idx"), "cycle": ("cycles", "cycle"),
                      "snapshot": ("snapshots", "idx")}.get(kind, (None, None))
        if kind == "job":
            _, rows = self._rows("SELECT job_json FROM jobs WHERE id = ? AND job_json IS NOT NULL", (jid,))
        elif table is None:
            raise UsageError(f"kind = {kind!r}: must be state, cycle, snapshot or job")
        elif index >= 0:
            _, rows = self._rows(f"SELECT json FROM {table} WHERE job_id = ? AND {key} = ?", (jid, int(index)))
        else:
            _, rows = self._rows(f"SELECT json FROM {table} WHERE job_id = ? ORDER BY {key}", (jid,))
        return [parse_row(r[0], f"job {jid} {kind}") for r in rows]

    def histograms(self, job, state: int) -> Histograms:
        """The contact-angle and overlap counts of one state (table ``histograms``)."""
        jid = int(getattr(job, "id", job))
        _, rows = self._rows("SELECT kind, counts FROM histograms WHERE job_id = ? AND idx = ?", (jid, int(state)))
        counts = {k: json.loads(c) for k, c in rows}
        if not counts:
            raise UsageError(f"job {jid} has no state {state}")
        _, js = self._rows("SELECT json FROM states WHERE job_id = ? AND idx = ?", (jid, int(state)))
        overflow = parse_row(js[0][0], f"job {jid} state {state}").get("overlap_overflow") if js else None
        return Histograms.from_counts(jid, int(state), counts.get("angle", []), counts.get("overlap", []), overflow)

    def snapshot(self, job, which=None, cycle: Optional[int] = None) -> Snapshot:
        """One stored snapshot of a job, as ``Job.snapshot`` on the client."""
        jid = int(getattr(job, "id", job))
        _, heads = self._rows("SELECT idx, cycle, label FROM snapshots WHERE job_id = ? ORDER BY idx", (jid,))
        h = pick_snapshot([{"index": i, "cycle": c, "label": lab} for i, c, lab in heads], which, cycle, jid)
        return Snapshot.from_row(jid, self.rows(jid, "snapshot", h["index"])[0])
