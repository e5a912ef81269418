"""The study's stated numbers and findings, each judged against granlab's values.

Every claim yields one row: granlab's value, its seed spread, the study's
value, and a verdict. A number agrees when it lies within twice the seed
spread (standard deviation over seeds) of the study's, or within the claim's
own tolerance where the study states one (``"+-10%"``); otherwise the row
says by how much it differs. A trend (a slope's sign) holds when the fitted
slope is more than two standard errors from zero in the stated direction,
and "independent of" holds when it is within two. A claim with no finished
job says so ("no data"), it is never left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np
import pandas as pd

from .collect import Data
from .figures import cycle_values, phi_min_values, seed_stats, theory_fit, overlap_density
from .spec import ClaimDef

AGREES, DIFFERS, NO_DATA = "agrees", "differs", "no data"


@dataclass
class ClaimResult:
    claim: ClaimDef
    granlab: str = ""
    spread: str = ""
    stated: str = ""
    verdict: str = NO_DATA
    detail: str = ""
    jobs: List[int] = field(default_factory=list)

    def row(self, box: float) -> Dict[str, Any]:
        c = self.claim
        return {"id": c.id, "source": c.source, "claim": c.text, "granlab": self.granlab, "seed_spread": self.spread,
                "study": self.stated, "box_rmax": box, "verdict": self.verdict, "detail": self.detail,
                "explained": c.explained if self.verdict == DIFFERS else "", "jobs": len(self.jobs)}


def _fmt(v: float) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    a = abs(v)
    if a >= 1000:
        return f"{v:,.0f}"
    if a >= 10:
        return f"{v:.1f}"
    if a >= 1:
        return f"{v:.3g}"
    return f"{v:.3g}"


def _state_values(data: Data, c: ClaimDef) -> pd.DataFrame:
    rows = []
    q = c.get("quantity")
    for j in data.done_jobs(c.sweep, c.where).itertuples():
        if c.get("state") == "start":
            idx = 0
        else:
            last = data.cycle_of(j.job_id, c.get("cycle", "last"))
            idx = data.final_load_index(j.job_id, last) if last is not None else None
        if idx is None:
            continue
        if q == "grains":  # the study counts every grain of the box, pistons included
            v = data.box_grains.get(int(j.job_id))
        else:
            s = data.states[(data.states.job_id == j.job_id) & (data.states.idx == idx)]
            v = float(s[q].iloc[0]) if not s.empty else None
        if v is not None:
            rows.append({"job_id": j.job_id, "mu": j.mu, "polydispersity": j.polydispersity,
                         "angularity": j.angularity, "seed": j.seed, "value": float(v)})
    return pd.DataFrame(rows, columns=["job_id", "mu", "polydispersity", "angularity", "seed", "value"])


def _values(data: Data, c: ClaimDef) -> pd.DataFrame:
    if "state" in c.raw:
        return _state_values(data, c)
    return cycle_values(data, c.sweep, c.where, c.get("cycle", "last"), c.get("quantity"))


def _judge_number(r: ClaimResult, g: float, spread: float, stated: float, tol: Optional[float]) -> None:
    r.granlab, r.spread, r.stated = _fmt(g), _fmt(spread), _fmt(stated)
    diff = g - stated
    allowed = 2 * spread if math.isfinite(spread) else 0.0
    if tol is not None:
        allowed = max(allowed, tol * abs(stated))
    rel = diff / stated if stated else math.nan
    if abs(diff) <= allowed:
        r.verdict = AGREES
        r.detail = f"{rel:+.1%} from the study, within " + ("its stated tolerance" if tol is not None and
                                                              allowed == tol * abs(stated) else "2 seed spreads")
    else:
        r.verdict = DIFFERS
        sig = (f", {abs(diff) / spread:.1f} seed spreads" if math.isfinite(spread) and spread > 0
               else ", one seed: judged without a spread" if not math.isfinite(spread) else "")
        r.detail = f"differs by {diff:+.3g} ({rel:+.1%}{sig})"


def _value(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    v = _values(data, c)
    if v.empty:
        return
    r.jobs = list(v.job_id)
    stated = float(c.get("stated"))
    if c.get("scales_with_box"):
        stated *= (data.programme.box / data.programme.study_box) ** float(c.get("scales_with_box"))
    over = c.get("over")
    variation = None  # (max - min) / mean over the axis, when the claim bounds it
    if over:
        per_seed = v.groupby("seed").value.mean()
        g, spread = float(per_seed.mean()), float(per_seed.std(ddof=1)) if len(per_seed) > 1 else math.nan
        per_x = v.groupby(over).value.mean()
        if c.get("max_variation") is not None:
            variation = float((per_x.max() - per_x.min()) / per_x.mean())
            r.detail = f"variation over {over} {variation:.1%} (study: < {c.get('max_variation'):.0%}); "
    else:
        g = float(v.value.mean())
        spread = float(v.value.std(ddof=1)) if len(v) > 1 else math.nan
    prefix = r.detail
    _judge_number(r, g, spread, stated, c.get("tolerance"))
    if variation is not None and variation > float(c.get("max_variation")):
        r.verdict = DIFFERS
    r.detail = prefix + r.detail
    if c.get("scales_with_box"):
        r.detail += f" (the study's {c.get('stated'):g} scaled to a {data.programme.box:g} Rmax box)"


def _slope_fit(per_x: pd.DataFrame, x: str):
    xs, ys = per_x[x].to_numpy(float), per_x["mean"].to_numpy(float)
    if len(xs) < 3:
        return math.nan, math.nan
    A = np.vstack([xs, np.ones_like(xs)]).T
    coef, res, *_ = np.linalg.lstsq(A, ys, rcond=None)
    resid = ys - A @ coef
    s2 = float(resid @ resid) / (len(xs) - 2)
    se = math.sqrt(s2 / float(((xs - xs.mean()) ** 2).sum()))
    # Seed noise of the means also bounds the slope's error.
    if per_x["std"].notna().any():
        sem = per_x["std"].fillna(0).to_numpy() / np.sqrt(per_x["n"].clip(lower=1).to_numpy())
        se = max(se, math.sqrt(float((sem ** 2).mean()) / float(((xs - xs.mean()) ** 2).sum())))
    return float(coef[0]), se


def _per_x(data: Data, c: ClaimDef, r: ClaimResult) -> Optional[pd.DataFrame]:
    """The claim's values as mean, std and count over seeds per value of its axis (None: no job)."""
    v = _values(data, c)
    if v.empty:
        return None
    r.jobs = list(v.job_id)
    return seed_stats(v, c.get("x")).sort_values(c.get("x")).reset_index(drop=True)


def _slope(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    x = c.get("x")
    per_x = _per_x(data, c, r)
    if per_x is None:
        return
    b, se = _slope_fit(per_x, x)
    if not math.isfinite(b):
        r.detail = f"{len(per_x)} {x} values: too few for a slope"
        return
    span = float(per_x[x].max() - per_x[x].min())
    mean = float(per_x["mean"].mean())
    r.granlab = f"slope {b:+.3g} +- {se:.2g} per unit {x}"
    r.spread = _fmt(float(per_x["std"].mean()))
    r.stated = {1: "rises", -1: "falls", 0: "independent"}[int(c.get("sign"))]
    change = b * span / mean if mean else math.nan
    sign = int(c.get("sign"))
    if sign == 0:
        ok = abs(b) <= 2 * se
    else:
        ok = b * sign > 2 * se
    r.verdict = AGREES if ok else DIFFERS
    r.detail = f"change over the {x} range {change:+.1%} of the mean; slope/se = {b / se:+.1f}" if se > 0 else ""


def _above_x(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    x = c.get("x")
    per_x = _per_x(data, c, r)
    if per_x is None:
        return
    gap = per_x["mean"] - per_x[x]
    r.granlab = f"min (mu_M - {x}) = {gap.min():+.3f} at {x} = {per_x[x][gap.idxmin()]:g}"
    r.spread = _fmt(float(per_x["std"].mean()))
    r.stated = f"mu_M > {x} everywhere"
    r.verdict = AGREES if (gap > 0).all() else DIFFERS
    r.detail = f"{int((gap > 0).sum())} of {len(gap)} {x} values above"


def _saturates(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    x = c.get("x")
    p = _per_x(data, c, r)
    if p is None:
        return
    if len(p) < 6:
        r.detail = f"{len(p)} {x} values: too few to see saturation"
        return
    third = len(p) // 3
    lo, hi = p.iloc[:third + 1], p.iloc[-(third + 1):]
    s_lo = np.polyfit(lo[x], lo["mean"], 1)[0]
    s_hi = np.polyfit(hi[x], hi["mean"], 1)[0]
    top = p.iloc[-1]
    r.granlab = f"slope {s_lo:.2f} at small {x}, {s_hi:.2f} at large; mu_M({top[x]:g}) = {top['mean']:.3f}"
    r.spread = _fmt(float(p["std"].mean()))
    r.stated = "saturates, mu_M < mu at large mu"
    ok = s_hi < 0.5 * s_lo and top["mean"] < top[x]
    r.verdict = AGREES if ok else DIFFERS
    r.detail = f"large-{x} slope is {s_hi / s_lo:.0%} of the small-{x} slope" if s_lo else ""


def _phi_min(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    v = phi_min_values(data, c.sweep, c.where, c.get("cycle"))
    if v.empty:
        return
    r.jobs = list(v.job_id)
    p = seed_stats(v, "mu")
    stated = {float(k): float(x) for k, x in c.get("stated_by_mu").items()}
    diffs, agree = [], 0
    for row in p.itertuples():
        s = next((sv for m, sv in stated.items() if abs(m - row.mu) < 1e-9), None)
        if s is None or not math.isfinite(row.mean):
            continue
        d = row.mean - s
        diffs.append(d)
        if abs(d) <= max(2 * (row.std if math.isfinite(row.std) else 0), 0):
            agree += 1
    if not diffs:
        return
    r.granlab = ", ".join(f"{m:g}: {x:.1f}" for m, x in zip(p.mu, p["mean"]))
    r.spread = f"{p['std'].mean():.1f} deg (mean)"
    r.stated = ", ".join(f"{m:g}: {x:.1f}" for m, x in sorted(stated.items()))
    mean_d = float(np.mean(diffs))
    r.verdict = AGREES if agree == len(diffs) else DIFFERS
    r.detail = (f"{agree} of {len(diffs)} mu within 2 seed spreads; mean difference {mean_d:+.1f} deg, "
                f"largest {max(diffs, key=abs):+.1f} deg")


def _first_loading_change(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    q, sign = c.get("quantity"), int(c.get("sign"))
    changes = []
    for j in data.done_jobs(c.sweep, c.where).itertuples():
        st = data.states[(data.states.job_id == j.job_id) & (data.states.cycle == 1) & (data.states.phase == "load")]
        if len(st) < 2:
            continue
        st = st.sort_values("idx")
        changes.append(float(st[q].iloc[-1] - st[q].iloc[0]))
        r.jobs.append(int(j.job_id))
    if not changes:
        return
    ch = np.array(changes)
    r.granlab = f"change over the first loading {ch.mean():+.4f} (mean of {len(ch)} jobs)"
    r.spread = _fmt(float(ch.std(ddof=1)) if len(ch) > 1 else math.nan)
    r.stated = "rises" if sign > 0 else "falls"
    n_ok = int((ch * sign > 0).sum())
    r.verdict = AGREES if n_ok == len(ch) else DIFFERS
    r.detail = f"{n_ok} of {len(ch)} jobs in the stated direction"


def _theory(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    sim, phi = theory_fit(data, c.sweep, c.where, c.get("cycle"))
    if sim.empty or not math.isfinite(phi):
        return
    if len(sim) < 3:
        r.detail = f"{len(sim)} mu values: too few to judge a curve"
        return
    if c.get("phi_min_by_mu"):
        from .figures import theory_at
        sim["theory"] = theory_at(data, c.sweep, c.where, sim, c.get("phi_min_by_mu"))
        phi = math.nan
    for mu in sim.mu:
        r.jobs.extend(int(j) for j in data.done_jobs(c.sweep, {**c.where, "mu": mu}).job_id)
    rel = (sim["theory"] - sim["mean"]) / sim["mean"]
    worst = float(rel.abs().max())
    tol = float(c.get("tolerance", 0.1))
    r.granlab = (f"one phi_min = {phi:.1f} deg" if math.isfinite(phi) else "the study's phi_min per mu") + \
        f"; worst |theory - mu_M| / mu_M = {worst:.1%}"
    r.spread = _fmt(float(sim["std"].mean()))
    r.stated = "theory follows the non-rotating mu_M"
    r.verdict = AGREES if worst <= tol else DIFFERS
    r.detail = f"judged at {tol:.0%}; worst at mu = {sim.mu[rel.abs().idxmax()]:g}"


def _overlap_quantile(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    from ..records import OVERLAP_HIST_MAX
    q, stated = float(c.get("quantile")), float(c.get("stated"))
    jobs = data.done_jobs(c.sweep, c.where)
    out = []
    for d, grp in jobs.groupby("polydispersity"):
        counts = overlap_density(data, grp.job_id)
        if counts.size == 0:
            continue
        r.jobs.extend(int(j) for j in grp.job_id)
        cdf = np.cumsum(counts) / counts.sum()
        k = int(np.searchsorted(cdf, q))
        out.append((d, (k + 1) * OVERLAP_HIST_MAX / len(counts)))
    if not out:
        return
    r.granlab = ", ".join(f"delta {d:g}: {x:.1%}" for d, x in out)
    r.stated = f"{q:.0%} of overlaps below {stated:.0%}"
    n_ok = sum(1 for _, x in out if x <= stated)
    r.verdict = AGREES if n_ok == len(out) else DIFFERS
    r.detail = f"{q:.0%} quantile (upper bin edge) below {stated:.0%} at {n_ok} of {len(out)} delta values"


def _match(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    q, cyc = c.get("quantity"), c.get("cycle", "last")
    a = cycle_values(data, c.get("a")["sweep"], c.get("a").get("where", {}), cyc, q)
    b = cycle_values(data, c.get("b")["sweep"], c.get("b").get("where", {}), cyc, q)
    if a.empty or b.empty:
        return
    r.jobs = list(a.job_id) + list(b.job_id)
    ma, mb = float(a.value.mean()), float(b.value.mean())
    sa = float(a.value.std(ddof=1)) if len(a) > 1 else 0.0
    sb = float(b.value.std(ddof=1)) if len(b) > 1 else 0.0
    spread = math.hypot(sa, sb)
    r.granlab = f"{ma:.3f} against {mb:.3f}"
    r.spread = _fmt(spread)
    r.stated = "equal"
    r.verdict = AGREES if abs(ma - mb) <= 2 * spread else DIFFERS
    r.detail = f"difference {ma - mb:+.3f} ({(ma - mb) / mb:+.1%})"


def drift_per_cycle(series: pd.Series, last: int = 5) -> float:
    """Relative change per cycle over the last ``last`` cycles (least-squares slope / mean)."""
    s = series.dropna()
    if len(s) < 3:
        return math.nan
    s = s.iloc[-last:]
    x = np.arange(len(s), dtype=float)
    b = np.polyfit(x, s.to_numpy(float), 1)[0]
    return float(b / s.mean())


def _drift(data: Data, c: ClaimDef, r: ClaimResult) -> None:
    """Stationary as the worker's limit-cycle rule has it (dem/stationarity.h): over the last 5
    cycles the trend moves the quantity by at most the tolerance and no cycle strays further."""
    q, stated = c.get("quantity"), float(c.get("stated"))
    drifts, steady = [], 0
    for j in data.done_jobs(c.sweep, c.where).itertuples():
        cy = data.cycles[data.cycles.job_id == j.job_id].sort_values("cycle")
        d = drift_per_cycle(cy[q])
        if not math.isfinite(d):
            continue
        w = cy[q].dropna().iloc[-5:]
        scatter = float((w - w.mean()).abs().max() / abs(w.mean()))
        steady += abs(d) * (len(w) - 1) <= stated and scatter <= stated
        drifts.append(d)
        r.jobs.append(int(j.job_id))
    if not drifts:
        return
    d = np.array(drifts)
    r.granlab = f"drift {d.mean():+.2%} per cycle over the last 5 cycles ({d.mean() * 4:+.1%} across them)"
    r.spread = f"{d.std(ddof=1):.2%}" if len(d) > 1 else "-"
    r.stated = f"varies < +-{stated:.1%}"
    r.verdict = AGREES if steady == len(d) else DIFFERS
    r.detail = f"{steady} of {len(d)} jobs stationary by the study's tolerance over their last 5 cycles"


_KINDS = {"value": _value, "slope": _slope, "above_x": _above_x, "saturates": _saturates, "phi_min": _phi_min,
          "first_loading_change": _first_loading_change, "theory": _theory, "overlap_quantile": _overlap_quantile,
          "match": _match, "drift": _drift}


def judge(data: Data, c: ClaimDef) -> ClaimResult:
    r = ClaimResult(claim=c)
    _KINDS[c.kind](data, c, r)
    if r.verdict == NO_DATA and not r.detail:
        r.detail = "no finished job for this claim yet"
    return r


def claims_table(data: Data) -> pd.DataFrame:
    rows = [judge(data, c).row(data.programme.box) for c in data.programme.claims]
    return pd.DataFrame(rows, columns=["id", "source", "claim", "granlab", "seed_spread", "study", "box_rmax",
                                       "verdict", "detail", "explained", "jobs"])
