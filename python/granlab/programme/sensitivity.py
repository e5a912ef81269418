"""One modelling choice at a time against the default: the sensitivity table.

Two kinds of row:
- a sweep of the programme that differs from the reference sweep in scene
  keys (``"scene": {"eps_max": 0.12}``): the same jobs (mu, rotation, seeds)
  run with that choice;
- an analysis of the reference sweep's own stored states that the study
  leaves open: the Mohr envelope without cohesion (``mohr_c0``), with the
  Love-Weber sigma_xx instead of the line's (``mohr_lw``), fitted to the
  upper half of the loading only (``mohr_upper``), and the porosity from the
  union of the disks instead of the sum of their areas (``porosity_union``).
Each row gives, per (mu, rotation), the change of the last cycle's mu_M, Z,
porosity, K_final and mean overlap at the final loading state, with the seed
spread of the change (the two sides' standard deviations combined).
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional

import numpy as np
import pandas as pd

from .collect import Data
from .figures import FigureData

QUANTITIES = [("mu_m", "d_mu_m"), ("coordination", "d_z"), ("porosity", "d_porosity"), ("k_final_mpa", "d_k_mpa"),
              ("mean_overlap", "d_overlap")]
ANALYSES = {"mohr_c0", "mohr_lw", "mohr_upper", "porosity_union"}


def mohr_fit(sigma_yy: np.ndarray, sigma_xx: np.ndarray):
    """Least-squares envelope R = c cos(phi) + C sin(phi) of the circles (C centre, R radius): (mu_M, c).

    R = |sigma_yy - sigma_xx| / 2, as the worker's fit (dem/mohr_fit.h): the envelope is
    symmetric, and a cycle's first states can have sigma_xx > sigma_yy (stress locked in by unloading)."""
    C = (sigma_yy + sigma_xx) / 2
    R = np.abs(sigma_yy - sigma_xx) / 2
    if len(C) < 2:
        return math.nan, math.nan
    A = np.vstack([np.ones_like(C), C]).T
    (a, b), *_ = np.linalg.lstsq(A, R, rcond=None)
    if not -1 < b < 1:
        return math.nan, math.nan
    phi = math.asin(b)
    return math.tan(phi), a / math.cos(phi)


def union_lens_fraction(snap) -> float:
    """Area of the pairwise overlaps (lenses) of sample grains' contacts over the sample's area.

    The sum-of-areas porosity counts a lens twice; the union porosity is larger by this
    fraction (triple overlaps, rare at these overlaps, are neglected)."""
    pos, r = snap.positions, snap.radii
    sample = snap.group == 0
    lens = 0.0
    for i, j in snap.contacts:
        if not (sample[i] and sample[j]):
            continue
        d = pos[j] - pos[i]
        d[0] -= snap.width * round(d[0] / snap.width)
        dist = float(np.hypot(*d))
        ri, rj = r[i], r[j]
        if dist >= ri + rj or dist <= abs(ri - rj):
            continue
        a1 = ri * ri * math.acos((dist * dist + ri * ri - rj * rj) / (2 * dist * ri))
        a2 = rj * rj * math.acos((dist * dist + rj * rj - ri * ri) / (2 * dist * rj))
        tri = 0.5 * math.sqrt(max((-dist + ri + rj) * (dist + ri - rj) * (dist - ri + rj) * (dist + ri + rj), 0.0))
        lens += a1 + a2 - tri
    area = snap.width * (snap.face_top - snap.face_bottom)
    return lens / area if area > 0 else math.nan


def _per_job(data: Data, sweep: str, analysis: Optional[str]) -> pd.DataFrame:
    rows = []
    for j in data.done_jobs(sweep, {}).itertuples():
        last = data.cycle_of(j.job_id, "last")
        if last is None:
            continue
        cy = data.cycles[(data.cycles.job_id == j.job_id) & (data.cycles.cycle == last)].iloc[0]
        fl = data.final_load_index(j.job_id, last)
        st = data.states[(data.states.job_id == j.job_id) & (data.states.idx == fl)]
        v = {"job_id": int(j.job_id), "mu": j.mu, "rotation": bool(j.rotation), "seed": int(j.seed),
             "mu_m": float(cy.mu_m), "coordination": float(cy.coordination), "porosity": float(cy.porosity),
             "k_final_mpa": float(cy.k_final_mpa),
             "mean_overlap": float(st.mean_overlap.iloc[0]) if not st.empty else math.nan}
        if analysis == "mohr_c0":
            v["mu_m"] = float(cy.mu_m_c0)
        elif analysis == "mohr_lw":
            v["mu_m"] = float(data.cycle_rows.get((int(j.job_id), last), {}).get("mu_m_lw") or math.nan)
        elif analysis == "mohr_upper":
            load = data.loading_states(int(j.job_id), last)
            top = load[load.sigma_yy_mpa >= 0.5 * load.sigma_yy_mpa.max()]
            v["mu_m"] = mohr_fit(top.sigma_yy_mpa.to_numpy(), top.sigma_xx_mpa.to_numpy())[0]
        elif analysis == "porosity_union":
            snap = data.final_snapshots.get(int(j.job_id))
            v["porosity"] = v["porosity"] + union_lens_fraction(snap) if snap is not None else math.nan
        rows.append(v)
    return pd.DataFrame(rows)


def table(data: Data, fig, out: FigureData) -> None:
    """Rows (choice, mu, rotation): the mean over seeds of the change, paired by seed (a seed is the same
    deposit under both choices, so the deposit's noise cancels), and its spread (std over seeds)."""
    ref = fig.get("reference")
    base = _per_job(data, ref, None)
    if base.empty:
        out.missing.append(f"sweep {ref}: no finished job")
        out.frames["table"] = pd.DataFrame()
        return
    out.jobs.update(int(j) for j in base.job_id)
    key = ["mu", "rotation", "seed"]
    rows: List[Dict] = []
    variants = [(s.id, None, s.what) for s in data.programme.sweeps if s.id != ref]
    variants += [(a, a, (fig.get("analyses_what") or {}).get(a, "")) for a in fig.get("analyses", [])]
    for name, analysis, what in variants:
        df = _per_job(data, ref if analysis else name, analysis)
        if df.empty:
            out.missing.append(f"{name}: no finished job")
            continue
        out.jobs.update(int(j) for j in df.job_id)
        m = base.merge(df, on=key, suffixes=("_ref", ""))
        unpaired = len(base) - len(m)
        if unpaired:
            out.missing.append(f"{name}: {unpaired} of {len(base)} reference jobs have no finished counterpart")
        for (mu, rot), g in m.groupby(["mu", "rotation"]):
            row = {"choice": name, "what": what, "mu": mu, "rotation": "on" if rot else "off", "seeds": len(g)}
            for q, col in QUANTITIES:
                d = g[q] - g[q + "_ref"]
                row[col] = float(d.mean())
                row[col + "_spread"] = float(d.std(ddof=1)) if len(d) > 1 else math.nan
                row[q + "_ref"] = float(g[q + "_ref"].mean())
            rows.append(row)
    out.frames["table"] = pd.DataFrame(rows)
