"""A job's pictures and histograms as numpy arrays (shared by client and store)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
import pandas as pd

from ._json import json_object

# The keys of the worker's rows this module reads, by row type. Each is a key
# of the row contract's table (dem/row_fields.h); tests/dem/test_row_contract.cc
# checks that, and that no row key is read here without being listed.
ROW_KEYS = {
    "state": ("index", "angle_counts", "overlap_counts", "overlap_overflow"),
    "snapshot": ("format", "cycle", "index", "phase", "label", "length_unit_m", "width", "face_bottom", "face_top",
                 "particles_per_body", "x", "y", "r", "group", "vx", "vy", "spin", "grain_contacts",
                 "grain_rattler", "force_unit_n", "ci", "cj", "fn", "ft", "overlap", "sliding"),
}

# The overlap histogram covers [0, OVERLAP_HIST_MAX) of xi / (R_i + R_j);
# larger overlaps are counted in `overlap_overflow` (dem/measure.h).
OVERLAP_HIST_MAX = 0.3


@dataclass
class Snapshot:
    """One stored picture of a packing (dem/snapshot_json.h).

    Lengths are in units of Rmax (``length_unit_m`` metres), forces in units
    of the state's mean normal force (``force_unit_n`` newtons).
    ``positions`` is (N, 2), ``radii`` and ``group`` (0 sample, 1 bottom
    piston, 2 top piston) are (N,); ``contacts`` is (M, 2) particle indices
    with normal forces ``fn`` and tangential forces ``ft`` (M,). Clumps have
    ``particles_per_body`` = 3 consecutive particles per body.

    Format 2 (``format``; workers of this build) also has ``velocities``
    (N, 2, m/s), ``spin`` (N, rad/s), ``overlap`` (M, Rmax units) and
    ``sliding`` (M, bool), and per sample grain ``grain_contacts`` and
    ``grain_rattler``; in format 1 rows (older workers) they are empty.
    """

    job_id: int
    index: int
    cycle: int
    label: str
    phase: str
    positions: np.ndarray
    radii: np.ndarray
    group: np.ndarray
    contacts: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    width: float
    face_bottom: float
    face_top: float
    length_unit_m: float
    force_unit_n: float
    particles_per_body: int
    row: dict = field(repr=False, default_factory=dict)
    format: int = 1
    velocities: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))
    spin: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    overlap: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    sliding: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, dtype=bool))
    grain_contacts: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, dtype=np.int64))
    grain_rattler: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, dtype=bool))

    @classmethod
    def from_row(cls, job_id: int, row: dict) -> "Snapshot":
        x = np.asarray(row.get("x", []), dtype=np.float64)
        y = np.asarray(row.get("y", []), dtype=np.float64)
        ci = np.asarray(row.get("ci", []), dtype=np.int64)
        cj = np.asarray(row.get("cj", []), dtype=np.int64)
        return cls(job_id=job_id, index=int(row["index"]), cycle=int(row["cycle"]), label=row.get("label", ""),
                   phase=row.get("phase", ""), positions=np.column_stack([x, y]).reshape(len(x), 2),
                   radii=np.asarray(row.get("r", []), dtype=np.float64),
                   group=np.asarray(row.get("group", []), dtype=np.int8),
                   contacts=np.column_stack([ci, cj]).reshape(len(ci), 2),
                   fn=np.asarray(row.get("fn", []), dtype=np.float64),
                   ft=np.asarray(row.get("ft", []), dtype=np.float64),
                   width=float(row.get("width", np.nan)), face_bottom=float(row.get("face_bottom", np.nan)),
                   face_top=float(row.get("face_top", np.nan)),
                   length_unit_m=float(row.get("length_unit_m", np.nan)),
                   force_unit_n=float(row.get("force_unit_n", np.nan)),
                   particles_per_body=int(row.get("particles_per_body", 1)), row=row,
                   format=int(row.get("format", 1)),
                   velocities=np.column_stack([np.asarray(row.get("vx", []), dtype=np.float64),
                                               np.asarray(row.get("vy", []), dtype=np.float64)]).reshape(-1, 2),
                   spin=np.asarray(row.get("spin", []), dtype=np.float64),
                   overlap=np.asarray(row.get("overlap", []), dtype=np.float64),
                   sliding=np.asarray(row.get("sliding", []), dtype=bool),
                   grain_contacts=np.asarray(row.get("grain_contacts", []), dtype=np.int64),
                   grain_rattler=np.asarray(row.get("grain_rattler", []), dtype=bool))


@dataclass
class Histograms:
    """The contact-angle and overlap counts of one state.

    ``angle_counts[k]`` counts contacts whose angle from the vertical lies in
    [``angle_edges_deg[k]``, ``angle_edges_deg[k+1]``) over [-90, 90) degrees;
    ``overlap_counts[k]`` those whose overlap xi / (R_i + R_j) lies in
    [``overlap_edges[k]``, ``overlap_edges[k+1]``) over [0, 0.3), and
    ``overlap_overflow`` those beyond. ``angles`` and ``overlaps`` give the
    same as DataFrames (``lo``, ``hi``, ``count``).
    """

    job_id: int
    state: int
    angle_counts: np.ndarray
    overlap_counts: np.ndarray
    overlap_overflow: Optional[int] = None

    @property
    def angle_edges_deg(self) -> np.ndarray:
        n = len(self.angle_counts)
        return -90.0 + 180.0 * np.arange(n + 1) / n

    @property
    def overlap_edges(self) -> np.ndarray:
        n = len(self.overlap_counts)
        return OVERLAP_HIST_MAX * np.arange(n + 1) / n

    @staticmethod
    def _frame(edges: np.ndarray, counts: np.ndarray) -> pd.DataFrame:
        return pd.DataFrame({"lo": edges[:-1], "hi": edges[1:], "count": counts})

    @property
    def angles(self) -> pd.DataFrame:
        return self._frame(self.angle_edges_deg, self.angle_counts)

    @property
    def overlaps(self) -> pd.DataFrame:
        return self._frame(self.overlap_edges, self.overlap_counts)

    @classmethod
    def from_counts(cls, job_id: int, state: int, angle: Sequence[int], overlap: Sequence[int],
                    overflow: Optional[int] = None) -> "Histograms":
        return cls(job_id=job_id, state=state, angle_counts=np.asarray(angle, dtype=np.int64),
                   overlap_counts=np.asarray(overlap, dtype=np.int64),
                   overlap_overflow=None if overflow is None else int(overflow))

    @classmethod
    def from_state_row(cls, job_id: int, row: dict) -> "Histograms":
        return cls.from_counts(job_id, int(row["index"]), row.get("angle_counts", []),
                               row.get("overlap_counts", []), row.get("overlap_overflow"))


def parse_row(text: str, what: str) -> dict:
    return json_object(text, f"{what}: the stored row")


def pick_snapshot(heads: Sequence[dict], which, cycle: Optional[int], job_id: int) -> dict:
    """The snapshot to load: ``which`` a state index, a label ("start", "final_load",
    "end"; with ``cycle`` that cycle's, else the last), or None (the last
    final-loading state, else the last snapshot: what ``granlab plot packing`` shows)."""
    from .errors import UsageError

    have = ", ".join(f"{h['index']} ({h['label']}, cycle {h['cycle']})" for h in heads) or "none"
    if not heads:
        raise UsageError(f"job {job_id} has no snapshot (the worker stores one at the deposit, at each final "
                         "loading state and at each cycle's end)")
    if which is None:
        best = heads[-1]
        for h in heads:
            if h["label"] == "final_load":
                best = h
        return best
    if isinstance(which, str):
        match = [h for h in heads if h["label"] == which and (cycle is None or h["cycle"] == cycle)]
        if not match:
            raise UsageError(f"snapshot {which!r}" + (f" of cycle {cycle}" if cycle is not None else "") +
                             f": job {job_id} has none; its snapshots: {have}")
        return match[-1]
    if isinstance(which, bool) or not isinstance(which, (int, np.integer)):
        raise UsageError(f"snapshot: {which!r} is neither a state index nor a label (start, final_load, end)")
    for h in heads:
        if h["index"] == int(which):
            return h
    raise UsageError(f"snapshot {int(which)}: job {job_id} has no snapshot at that state; its snapshots: {have}")
