"""Typed DataFrames from the server's tables (text cells) and the store's rows.

Columns keep the server's names, which are the CLI's ``--format csv`` names.
Types by column name: integers (``job_id``, ``idx``, ``cycle``, ``seed``,
``steps``, ``jobs_done``, ``jobs_total``, ...) are ``int64`` (``Int64``
when a cell is empty), flags (``rotation``, ``converged``, ``complete``,
``stationary``) are ``bool`` (``boolean`` when a cell is empty), names
(``phase``, ``status``, ...) are text, everything else is ``float64`` with
NaN for an empty cell (a NULL in the store: no fit, or no finished seed).
"""

from __future__ import annotations

from typing import Iterable, List, Sequence

import numpy as np
import pandas as pd

INT_COLUMNS = frozenset({
    "job_id", "idx", "cycle", "seed", "steps", "jobs_done", "jobs_total", "summary_cycle", "limit_cycle",
    "id", "sweep_id", "jobs", "queued", "running", "done", "failed", "cancelled", "attempts", "states_done",
    "cycles_planned", "index", "first_seed", "seeds",
})
BOOL_COLUMNS = frozenset({"rotation", "converged", "complete", "stationary"})
TEXT_COLUMNS = frozenset({
    "phase", "status", "scene_hash", "code_version", "name", "owner", "created", "label", "worker_host", "error",
})


def _as_bool(v):
    if v is None or v == "":
        return None
    if isinstance(v, str):
        if v == "true":
            return True
        if v == "false":
            return False
        raise ValueError(f"{v!r} is not true/false")
    return bool(v)


def _as_int(v):
    if v is None or v == "":
        return None
    return int(v)


def _as_float(v):
    if v is None or v == "":
        return np.nan
    return float(v)


def column(name: str, cells: Sequence) -> pd.Series:
    """One typed column from text cells or native values (None / "" = missing)."""
    if name in BOOL_COLUMNS:
        vals = [_as_bool(c) for c in cells]
        if any(v is None for v in vals):
            return pd.Series(pd.array(vals, dtype="boolean"), name=name)
        return pd.Series(np.array(vals, dtype=bool), name=name)
    if name in INT_COLUMNS:
        vals = [_as_int(c) for c in cells]
        if any(v is None for v in vals):
            return pd.Series(pd.array(vals, dtype="Int64"), name=name)
        return pd.Series(np.array(vals, dtype=np.int64), name=name)
    if name in TEXT_COLUMNS:
        return pd.Series(["" if c is None else str(c) for c in cells], dtype=object, name=name)
    try:
        return pd.Series(np.array([_as_float(c) for c in cells], dtype=np.float64), name=name)
    except (TypeError, ValueError):  # a column this client does not know, and not numeric
        return pd.Series(["" if c is None else str(c) for c in cells], dtype=object, name=name)


def frame(columns: Sequence[str], rows: Iterable[Sequence]) -> pd.DataFrame:
    """A DataFrame with the given column order, typed by ``column``."""
    rows = list(rows)
    cols: List[pd.Series] = []
    for k, name in enumerate(columns):
        cols.append(column(name, [r[k] if k < len(r) else None for r in rows]))
    return pd.DataFrame({name: col for name, col in zip(columns, cols)}, columns=list(columns))
