"""The stored results a programme's report is built from, fetched once.

``collect`` asks the server (a ``granlab.Client``) for each programme sweep's
jobs, cycle rows and state rows, plus the few full rows the figures need (the
worker's cycle rows for K curves and angle histograms, the job rows for
phi_min, the deposit's and the last final loading state's histograms). The
result, ``Data``, is what every figure and claim reads: pandas frames keyed
by the programme's sweep ids, so a figure never goes back to the server.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import pandas as pd

from .spec import Programme

JOB_COLUMNS = ["job_id", "sweep", "status", "mu", "polydispersity", "angularity", "rotation", "seed",
               "scene_hash", "code_version", "wall_s", "error", "cycles_planned"]


@dataclass
class Data:
    programme: Programme
    sweep_ids: Dict[str, int]                      # programme sweep id -> server sweep id
    jobs: pd.DataFrame                             # JOB_COLUMNS, one row per (sweep, job)
    cycles: pd.DataFrame                           # the cycles table + sigma0_mpa + last (bool), done jobs only
    states: pd.DataFrame                           # the states table, done jobs only
    cycle_rows: Dict[Tuple[int, int], dict] = field(default_factory=dict)   # (job, cycle) -> worker's cycle row
    job_rows: Dict[int, dict] = field(default_factory=dict)                 # job -> worker's job row
    state_rows: Dict[Tuple[int, int], dict] = field(default_factory=dict)   # (job, state index) -> state row
    snapshots: Dict[int, Any] = field(default_factory=dict)                 # job -> Snapshot (packing figures)
    final_snapshots: Dict[int, Any] = field(default_factory=dict)           # job -> last final_load Snapshot
    box_grains: Dict[int, int] = field(default_factory=dict)                # job -> grains in the box (sample + pistons)

    def done_jobs(self, sweep: str, where: Dict[str, Any]) -> pd.DataFrame:
        return select(self.jobs[(self.jobs.sweep == sweep) & (self.jobs.status == "done")], where)

    def all_jobs(self, sweep: str, where: Dict[str, Any]) -> pd.DataFrame:
        return select(self.jobs[self.jobs.sweep == sweep], where)

    def cycle_of(self, job_id: int, cycle) -> Optional[int]:
        """A cycle number of a done job: ``cycle`` itself if the job has it, its last for "last"."""
        c = self.cycles[self.cycles.job_id == job_id]
        if c.empty:
            return None
        if cycle == "last":
            return int(c.cycle.max())
        return int(cycle) if int(cycle) in set(c.cycle) else None

    def loading_states(self, job_id: int, cycle: int) -> pd.DataFrame:
        """A cycle's loading states as the worker fits them: the previous cycle's last state (this
        cycle's first) and the states of this cycle's loading branch."""
        s = self.states[self.states.job_id == job_id]
        load = s[(s.cycle == cycle) & (s.phase == "load")]
        if cycle > 1:
            prev = s[s.cycle == cycle - 1]
            if not prev.empty:
                load = pd.concat([prev[prev.idx == prev.idx.max()], load])
        return load.sort_values("idx")

    def final_load_index(self, job_id: int, cycle: int) -> Optional[int]:
        s = self.states[(self.states.job_id == job_id) & (self.states.cycle == cycle) & (self.states.phase == "load")]
        return None if s.empty else int(s.idx.max())


def select(frame: pd.DataFrame, where: Dict[str, Any]) -> pd.DataFrame:
    """Rows whose parameters equal ``where``'s (numbers to 1e-9)."""
    m = np.ones(len(frame), dtype=bool)
    for k, v in where.items():
        col = frame[k]
        if isinstance(v, bool) or k == "seed":
            m &= (col == v).to_numpy()
        else:
            m &= np.isclose(col.to_numpy(dtype=float), float(v), rtol=0, atol=1e-9)
    return frame[m]


def _job_frame(sweep: str, jobs) -> pd.DataFrame:
    rows = [[j.id, sweep, j.status, j.mu, j.polydispersity, j.angularity, bool(j.rotation), j.seed, j.scene_hash,
             j.code_version, j.wall_s, j.error, j.cycles_planned] for j in jobs]
    return pd.DataFrame(rows, columns=JOB_COLUMNS)


def collect(client, programme: Programme, sweep_ids: Dict[str, int],
            progress: Callable[[str], None] = lambda s: None) -> Data:
    job_frames, cycle_frames, state_frames = [], [], []
    for s in programme.sweeps:
        sid = sweep_ids[s.id]
        progress(f"collecting sweep {s.id} (server sweep {sid})")
        sweep = client.sweep(sid)
        job_frames.append(_job_frame(s.id, sweep.jobs()))
        cycle_frames.append(sweep.cycles())
        state_frames.append(sweep.states())
    jobs = pd.concat(job_frames, ignore_index=True)
    done = set(jobs.job_id[jobs.status == "done"])
    cycles = pd.concat(cycle_frames, ignore_index=True).drop_duplicates(["job_id", "cycle"])
    cycles = cycles[cycles.job_id.isin(done)].reset_index(drop=True)
    states = pd.concat(state_frames, ignore_index=True).drop_duplicates(["job_id", "idx"])
    states = states[states.job_id.isin(done)].reset_index(drop=True)
    data = Data(programme=programme, sweep_ids=dict(sweep_ids), jobs=jobs, cycles=cycles, states=states)

    # The worker's own rows where the tables have no column: K curves, sigma0,
    # angle histograms (cycle rows), phi_min (job row), histograms and grain
    # counts of the deposit and of each job's last final loading state.
    ids = sorted(done)
    for n, job_id in enumerate(ids):
        if n % 25 == 0:
            progress(f"reading the rows of job {n + 1} of {len(ids)}")
        job = client.job(int(job_id))
        for row in job.rows("cycle"):
            data.cycle_rows[(int(job_id), int(row["cycle"]))] = row
        res = job.result()
        if res is not None:
            data.job_rows[int(job_id)] = res
        last = data.cycle_of(int(job_id), "last")
        wanted = [0]
        if last is not None:
            fl = data.final_load_index(int(job_id), last)
            if fl is not None:
                wanted.append(fl)
        for idx in wanted:
            rows = job.rows("state", idx)
            if rows:
                data.state_rows[(int(job_id), idx)] = rows[0]
    for f in programme.figures:
        if f.kind == "packing":
            pick = data.done_jobs(f.sweep, f.where)
            if not pick.empty:
                jid = int(pick.job_id.iloc[0])
                data.snapshots[jid] = client.job(jid).snapshot(f.get("snapshot"))
        if f.kind == "sensitivity" and "porosity_union" in (f.get("analyses") or []):
            for jid in data.done_jobs(f.sweep, {}).job_id:
                data.final_snapshots[int(jid)] = client.job(int(jid)).snapshot("final_load")
    for c in programme.claims:
        if c.get("quantity") == "grains":
            for jid in data.done_jobs(c.sweep, c.where).job_id:
                snap = client.job(int(jid)).snapshot("start")
                data.box_grains[int(jid)] = len(snap.radii) // max(snap.particles_per_body, 1)
    sigma0 = [data.cycle_rows.get((int(j), int(c)), {}).get("sigma0_mpa") for j, c in zip(cycles.job_id, cycles.cycle)]
    data.cycles["sigma0_mpa"] = pd.to_numeric(pd.Series(sigma0, dtype=object), errors="coerce").astype(float)
    return data
