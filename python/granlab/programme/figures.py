"""Each figure of a programme as data: pandas frames, the jobs behind them, and what is missing.

``figure_data(data, fig)`` turns one ``FigureDef`` into a ``FigureData``
whose ``frames`` hold exactly the values drawn (the report draws them and
nothing else; ``Programme.figure`` in the Python API returns them). Every
job a figure should use but cannot (queued, running, failed, no such cycle)
is listed in ``missing``: nothing is dropped silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Set

import numpy as np
import pandas as pd

from . import theory
from .collect import Data, select
from .spec import AXES, FigureDef, Series


@dataclass
class FigureData:
    figure: FigureDef
    frames: Dict[str, pd.DataFrame] = field(default_factory=dict)
    jobs: Set[int] = field(default_factory=set)       # jobs whose values are drawn
    missing: List[str] = field(default_factory=list)  # what should be drawn and is not, and why
    notes: List[str] = field(default_factory=list)


def _missing_jobs(data: Data, sweep: str, where: Dict[str, Any], out: FigureData) -> None:
    allj = data.all_jobs(sweep, where)
    if allj.empty:
        out.missing.append(f"sweep {sweep}: no job matches {where or 'the sweep'}")
    for status, grp in allj[allj.status != "done"].groupby("status"):
        ids = ", ".join(str(i) for i in grp.job_id[:8]) + (" ..." if len(grp) > 8 else "")
        out.missing.append(f"sweep {sweep}: {len(grp)} job(s) {status} (jobs {ids})")


def cycle_values(data: Data, sweep: str, where: Dict[str, Any], cycle, quantity: str,
                 out: Optional[FigureData] = None) -> pd.DataFrame:
    """One row per done job: its parameters and ``quantity`` at ``cycle`` ("last": its last)."""
    jobs = data.done_jobs(sweep, where)
    rows = []
    for j in jobs.itertuples():
        c = data.cycle_of(j.job_id, cycle)
        if c is None:
            if out is not None:
                out.missing.append(f"job {j.job_id}: no cycle {cycle}")
            continue
        row = data.cycles[(data.cycles.job_id == j.job_id) & (data.cycles.cycle == c)].iloc[0]
        rows.append({"job_id": j.job_id, "mu": j.mu, "polydispersity": j.polydispersity, "angularity": j.angularity,
                     "rotation": j.rotation, "seed": j.seed, "cycle": c, "value": float(row[quantity])})
        if out is not None:
            out.jobs.add(int(j.job_id))
    return pd.DataFrame(rows, columns=["job_id", "mu", "polydispersity", "angularity", "rotation", "seed", "cycle",
                                       "value"])


def seed_stats(values: pd.DataFrame, x: str) -> pd.DataFrame:
    """Mean, standard deviation (ddof 1; NaN for one seed) and count over seeds per x."""
    if values.empty:
        return pd.DataFrame(columns=[x, "mean", "std", "n"])
    g = values.dropna(subset=["value"]).groupby(x).value
    return pd.DataFrame({"mean": g.mean(), "std": g.std(ddof=1), "n": g.count()}).reset_index()


def _axis(data: Data, fig: FigureDef, out: FigureData) -> None:
    x = fig.get("x")
    series: List[Series] = list(fig.series)
    if fig.get("series") == "cycles":
        jobs = data.done_jobs(fig.sweep, fig.where)
        n = int(data.cycles[data.cycles.job_id.isin(jobs.job_id)].cycle.max()) if not jobs.empty else 0
        series = [Series(label=f"cycle {c}", where={}, cycle=c, sweep=fig.sweep, y=fig.get("y"))
                  for c in range(1, n + 1)]
    frames = []
    for s in series:
        where = {**fig.where, **s.where}
        _missing_jobs(data, s.sweep, where, out)
        st = seed_stats(cycle_values(data, s.sweep, where, s.cycle, s.y, out), x)
        st.insert(0, "series", s.label)
        frames.append(st)
    out.frames["points"] = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _per_cycle(data: Data, fig: FigureDef, out: FigureData) -> None:
    """A cycle quantity against the cycle number, mean and spread over seeds, per series."""
    frames = []
    for s in fig.series:
        where = {**fig.where, **s.where}
        _missing_jobs(data, s.sweep, where, out)
        jobs = data.done_jobs(s.sweep, where)
        cy = data.cycles[data.cycles.job_id.isin(jobs.job_id)][["job_id", "cycle", s.y]].rename(columns={s.y: "value"})
        out.jobs.update(int(j) for j in jobs.job_id)
        st = seed_stats(cy, "cycle")
        st.insert(0, "series", s.label)
        frames.append(st)
    out.frames["points"] = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _single_job(data: Data, fig: FigureDef, out: FigureData, where=None) -> Optional[int]:
    where = fig.where if where is None else where
    _missing_jobs(data, fig.sweep, where, out)
    jobs = data.done_jobs(fig.sweep, where)
    if jobs.empty:
        return None
    if len(jobs) > 1:
        out.notes.append(f"{len(jobs)} jobs match; drawn: job {int(jobs.job_id.iloc[0])}")
    return int(jobs.job_id.iloc[0])


def _cycles_of(data: Data, job: int, spec) -> List[int]:
    have = sorted(set(data.cycles[data.cycles.job_id == job].cycle))
    if spec == "all":
        return have
    wanted = spec if isinstance(spec, list) else [spec]
    out = []
    for c in wanted:
        r = data.cycle_of(job, c)
        if r is not None and r not in out:
            out.append(r)
    return out


def _k_curve(data: Data, fig: FigureDef, out: FigureData) -> None:
    by = fig.get("series")
    rows = []
    if by is None:
        job = _single_job(data, fig, out)
        targets = [] if job is None else [(job, None)]
    else:
        _missing_jobs(data, fig.sweep, fig.where, out)
        jobs = data.done_jobs(fig.sweep, fig.where).sort_values(by)
        targets = [(int(j.job_id), getattr(j, by)) for j in jobs.itertuples()]
    for job, key in targets:
        for c in _cycles_of(data, job, fig.get("cycles")):
            row = data.cycle_rows.get((job, c), {})
            for sig, k in row.get("k_curve_mpa") or []:
                rows.append({"series": f"cycle {c}" if by is None else f"{AXES[by]} = {key:g}", "job_id": job,
                             "cycle": c, "sigma_yy_mpa": sig, "k_mpa": k})
            fit = {k: row.get(k) for k in ("k0_mpa", "a_mpa", "alpha", "sigma0_mpa")}
            if by is None and c == max(_cycles_of(data, job, fig.get("cycles"))) and None not in fit.values():
                out.frames["fit"] = pd.DataFrame([{"cycle": c, **fit}])
        out.jobs.add(job)
    out.frames["curves"] = pd.DataFrame(rows, columns=["series", "job_id", "cycle", "sigma_yy_mpa", "k_mpa"])


def _mohr(data: Data, fig: FigureDef, out: FigureData) -> None:
    job = _single_job(data, fig, out)
    circles, env = [], []
    if job is not None:
        out.jobs.add(job)
        for c in _cycles_of(data, job, fig.get("cycles")):
            for s in data.loading_states(job, c).itertuples():
                circles.append({"cycle": c, "idx": s.idx, "centre_mpa": (s.sigma_yy_mpa + s.sigma_xx_mpa) / 2,
                                "radius_mpa": abs(s.sigma_yy_mpa - s.sigma_xx_mpa) / 2})
            row = data.cycle_rows.get((job, c), {})
            env.append({"cycle": c, "mu_m": row.get("mu_m"), "cohesion_mpa": row.get("cohesion_mpa"),
                        "mu_m_c0": row.get("mu_m_c0")})
    out.frames["circles"] = pd.DataFrame(circles, columns=["cycle", "idx", "centre_mpa", "radius_mpa"])
    out.frames["envelopes"] = pd.DataFrame(env, columns=["cycle", "mu_m", "cohesion_mpa", "mu_m_c0"])


def phi_min_values(data: Data, sweep: str, where, cycle, out: Optional[FigureData] = None) -> pd.DataFrame:
    """phi_min (degrees) per done job at ``cycle``, from that cycle's final-loading angle histogram and mu_M."""
    rows = []
    for j in data.done_jobs(sweep, where).itertuples():
        c = data.cycle_of(j.job_id, cycle)
        row = data.cycle_rows.get((int(j.job_id), c)) if c is not None else None
        if row is None or row.get("mu_m") is None:
            if out is not None:
                out.missing.append(f"job {j.job_id}: no cycle {cycle} with a Mohr fit")
            continue
        phi = theory.solve_phi_min(j.mu, row.get("angle_counts", []), row["mu_m"])
        rows.append({"job_id": j.job_id, "mu": j.mu, "seed": j.seed, "cycle": c,
                     "value": math.degrees(phi) if phi is not None else math.nan})
        if out is not None:
            out.jobs.add(int(j.job_id))
            if phi is None:
                out.missing.append(f"job {j.job_id}: no phi_min solves Eq. 9 at cycle {c}")
    return pd.DataFrame(rows, columns=["job_id", "mu", "seed", "cycle", "value"])


def _phi_min(data: Data, fig: FigureDef, out: FigureData) -> None:
    _missing_jobs(data, fig.sweep, fig.where, out)
    frames = []
    for c in fig.get("cycles"):
        st = seed_stats(phi_min_values(data, fig.sweep, fig.where, c, out), "mu")
        st.insert(0, "series", f"cycle {c}")
        stated = (fig.get("study") or {}).get(f"cycle {c}", {})
        st["study"] = [stated.get(f"{m:g}", stated.get(f"{m:.1f}", math.nan)) for m in st.mu]
        frames.append(st)
    out.frames["points"] = pd.concat(frames, ignore_index=True)


def pooled_angles(data: Data, jobs, state: str) -> np.ndarray:
    total = None
    for j in jobs:
        if state == "start":
            row = data.state_rows.get((int(j), 0))
        else:
            last = data.cycle_of(int(j), "last")
            row = data.cycle_rows.get((int(j), last)) if last is not None else None
        counts = np.asarray((row or {}).get("angle_counts") or [], dtype=float)
        if counts.size:
            total = counts if total is None else total + counts
    return np.zeros(0) if total is None else total


def _angles(data: Data, fig: FigureDef, out: FigureData) -> None:
    rows = []
    for mu in fig.get("mu"):
        where = {**fig.where, "mu": mu}
        _missing_jobs(data, fig.sweep, where, out)
        jobs = list(data.done_jobs(fig.sweep, where).job_id)
        out.jobs.update(int(j) for j in jobs)
        for label, state in (("deposit", "start"), ("last final loading", "final_load")):
            counts = pooled_angles(data, jobs, state)
            if counts.size == 0:
                continue
            n = len(counts)
            dens = counts / counts.sum() / (180.0 / n)
            for k in range(n):
                rows.append({"series": f"mu = {mu:g}, {label}", "mu": mu, "state": label,
                             "angle_deg": -90 + 180 * (k + 0.5) / n, "density_per_deg": dens[k]})
    out.frames["density"] = pd.DataFrame(rows, columns=["series", "mu", "state", "angle_deg", "density_per_deg"])


def _states(data: Data, fig: FigureDef, out: FigureData) -> None:
    by, y = fig.get("series"), fig.get("y")
    frames = []
    for v in fig.get("values"):
        where = {**fig.where, by: v}
        job = _single_job(data, fig, out, where)
        if job is None:
            continue
        out.jobs.add(job)
        st = data.states[data.states.job_id == job][["idx", "cycle", "phase", y]].rename(columns={y: "value"})
        st.insert(0, "series", f"{AXES[by]} = {v:g}")
        frames.append(st)
    out.frames["curves"] = (pd.concat(frames, ignore_index=True) if frames
                            else pd.DataFrame(columns=["series", "idx", "cycle", "phase", "value"]))


def theory_fit(data: Data, sweep: str, where, cycle, out: Optional[FigureData] = None):
    """The simulated mu_M per mu (mean over seeds), the single phi_min that fits them best
    (least squares), and the theory at that phi_min on each mu's pooled angle histogram."""
    sim = seed_stats(cycle_values(data, sweep, where, cycle, "mu_m", out), "mu")
    hists = {}
    for mu in sim.mu:
        jobs = list(data.done_jobs(sweep, {**where, "mu": mu}).job_id)
        hists[mu] = pooled_angles(data, jobs, "final_load")
    grid = np.radians(np.arange(-89.5, 0.01, 0.1))
    best, best_err = None, math.inf
    for phi in grid:
        pred = np.array([theory.theory(mu, hists[mu], phi) for mu in sim.mu])
        if np.isnan(pred).any():
            continue
        err = float(np.sum((pred - sim["mean"].to_numpy()) ** 2))
        if err < best_err:
            best, best_err = phi, err
    if best is not None:
        sim["theory"] = [theory.theory(mu, hists[mu], best) for mu in sim.mu]
    else:
        sim["theory"] = math.nan
    return sim, (math.degrees(best) if best is not None else math.nan)


def theory_at(data: Data, sweep: str, where, sim: pd.DataFrame, phi_by_mu: Dict[str, float]) -> List[float]:
    """The theory on each mu's pooled final-loading histogram at a given phi_min per mu (degrees; NaN where none)."""
    out = []
    for mu in sim.mu:
        phi = phi_by_mu.get(f"{mu:g}", phi_by_mu.get(f"{mu:.1f}"))
        hist = pooled_angles(data, list(data.done_jobs(sweep, {**where, "mu": mu}).job_id), "final_load")
        out.append(theory.theory(mu, hist, math.radians(phi)) if phi is not None else math.nan)
    return out


def _theory(data: Data, fig: FigureDef, out: FigureData) -> None:
    _missing_jobs(data, fig.sweep, fig.where, out)
    sim, phi = theory_fit(data, fig.sweep, fig.where, fig.get("cycle"), out)
    if fig.get("phi_min_by_mu"):
        sim["theory_study_phi_min"] = theory_at(data, fig.sweep, fig.where, sim, fig.get("phi_min_by_mu"))
    out.frames["points"] = sim
    out.notes.append(f"one phi_min for every mu, fitted by least squares: {phi:.1f} degrees")


def overlap_density(data: Data, jobs) -> np.ndarray:
    total = None
    for j in jobs:
        last = data.cycle_of(int(j), "last")
        idx = data.final_load_index(int(j), last) if last is not None else None
        row = data.state_rows.get((int(j), idx)) if idx is not None else None
        counts = np.asarray((row or {}).get("overlap_counts") or [], dtype=float)
        if counts.size:
            total = counts if total is None else total + counts
    return np.zeros(0) if total is None else total


def _overlaps(data: Data, fig: FigureDef, out: FigureData) -> None:
    by = fig.get("series")
    _missing_jobs(data, fig.sweep, fig.where, out)
    jobs = data.done_jobs(fig.sweep, fig.where)
    rows = []
    from ..records import OVERLAP_HIST_MAX
    for v, grp in jobs.groupby(by):
        counts = overlap_density(data, grp.job_id)
        if counts.size == 0:
            continue
        out.jobs.update(int(j) for j in grp.job_id)
        n = len(counts)
        w = OVERLAP_HIST_MAX / n
        for k in range(n):
            rows.append({"series": f"{AXES[by]} = {v:g}", by: v, "overlap": (k + 0.5) * w,
                         "density": counts[k] / counts.sum() / w})
    out.frames["density"] = pd.DataFrame(rows, columns=["series", by, "overlap", "density"])


def _packing(data: Data, fig: FigureDef, out: FigureData) -> None:
    job = _single_job(data, fig, out)
    if job is not None:
        out.jobs.add(job)
        out.frames["job"] = pd.DataFrame([{"job_id": job, "snapshot": fig.get("snapshot")}])


def _sensitivity(data: Data, fig: FigureDef, out: FigureData) -> None:
    from .sensitivity import table
    table(data, fig, out)


_KINDS = {"sensitivity": _sensitivity, "per_cycle": _per_cycle, "axis": _axis, "k_curve": _k_curve, "mohr": _mohr, "phi_min": _phi_min, "angles": _angles,
          "states": _states, "theory": _theory, "overlaps": _overlaps, "packing": _packing}


def figure_data(data: Data, fig: FigureDef) -> FigureData:
    out = FigureData(figure=fig)
    _KINDS[fig.kind](data, fig, out)
    return out


def provenance(data: Data, jobs: Set[int]) -> Dict[str, Any]:
    """Code versions, scene hashes, seeds, box, cycles and CPU time of the jobs behind a figure."""
    j = data.jobs[data.jobs.job_id.isin(jobs)].drop_duplicates("job_id")
    cyc = data.cycles[data.cycles.job_id.isin(jobs)].groupby("job_id").cycle.max()
    return {"jobs": len(j), "code_versions": sorted(set(j.code_version)), "scene_hashes": sorted(set(j.scene_hash)),
            "seeds": sorted(int(s) for s in set(j.seed)), "box": data.programme.box,
            "cycles": sorted(int(c) for c in set(cyc)), "cpu_s": float(j.wall_s.sum())}
