"""The programme report: one self-contained HTML file (figures inline as SVG), plus each figure's data as CSV.

Every figure is drawn from ``FigureData.frames`` only, with the study's stated
numbers beside granlab's where the programme file gives them, its provenance
(code versions, scene hashes, seeds, box, cycles, CPU) under it, and what is
missing listed in words. The claims table comes first.
"""

from __future__ import annotations

import base64
import html
import io
import math
import os
import platform
import subprocess
import sys
from typing import Dict, List, Optional

import numpy as np
import pandas as pd

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from .claims import claims_table  # noqa: E402
from .collect import Data  # noqa: E402
from .figures import FigureData, figure_data, provenance  # noqa: E402
from .spec import AXES, CYCLE_QUANTITIES, STATE_QUANTITIES  # noqa: E402

STUDY_STYLE = dict(color="black", marker="x", linestyle="none", markersize=8, label="study (stated)")


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    plt.close(fig)
    s = buf.getvalue()
    return s[s.index("<svg"):]


def _label(q: str) -> str:
    return CYCLE_QUANTITIES.get(q) or STATE_QUANTITIES.get(q) or q


def _draw_axis(fd: FigureData, ax) -> None:
    f = fd.figure
    pts = fd.frames.get("points", pd.DataFrame())
    x = f.get("x")
    if not pts.empty:
        groups = list(pts.groupby("series", sort=False))
        graded = f.get("series") == "cycles"  # one series per cycle: blue (first) to yellow (last)
        for k, (name, g) in enumerate(groups):
            kw = {"color": plt.cm.viridis(k / max(len(groups) - 1, 1))} if graded else {}
            ax.errorbar(g[x], g["mean"], yerr=g["std"].fillna(0), marker="o", capsize=3, label=name,
                        markersize=3 if graded else 6, **kw)
    if f.get("diagonal"):
        lo, hi = (pts[x].min(), pts[x].max()) if not pts.empty else (0, 1)
        ax.plot([lo, hi], [lo, hi], color="grey", linestyle=":", label=f"mu_M = {AXES[x]}")
    st = f.get("study") or {}
    if "band" in st:
        ax.axhspan(st["band"][0], st["band"][1], color="black", alpha=0.08, label=st.get("label", "study"))
    if "line" in st:
        ax.axhline(st["line"], color="black", linestyle="--", label=st.get("label", "study"))
    ys = {s.y for s in f.series} or {f.get("y")}
    ax.set_xlabel(AXES[x])
    ax.set_ylabel(" / ".join(_label(y) for y in ys if y))


def _draw_per_cycle(fd: FigureData, ax) -> None:
    pts = fd.frames.get("points", pd.DataFrame())
    for name, g in (pts.groupby("series", sort=False) if not pts.empty else []):
        ax.errorbar(g["cycle"], g["mean"], yerr=g["std"].fillna(0), marker="o", capsize=3, label=name)
    ax.set_xlabel("cycle")
    ax.set_ylabel(" / ".join(sorted({_label(s.y) for s in fd.figure.series})))


def _draw_k_curve(fd: FigureData, ax) -> None:
    c = fd.frames["curves"]
    groups = list(c.groupby("series", sort=False))
    graded = fd.figure.get("series") is None  # one series per cycle
    for k, (name, g) in enumerate(groups):
        kw = {"color": plt.cm.viridis(k / max(len(groups) - 1, 1))} if graded else {}
        ax.plot(g["sigma_yy_mpa"], g["k_mpa"], marker=".", linewidth=0.8, label=name, **kw)
    fit = fd.frames.get("fit")
    st = (fd.figure.get("study") or {}).get("k_fit")
    s = np.geomspace(max(c["sigma_yy_mpa"].min(), 1e-3), c["sigma_yy_mpa"].max(), 100) if not c.empty else None
    if fit is not None and s is not None:
        r = fit.iloc[0]
        ax.plot(s, r.k0_mpa + r.a_mpa * np.clip(s / r.sigma0_mpa - 1, 0, None) ** r.alpha, color="black",
                label=f"granlab Eq. 7 fit, cycle {int(r.cycle)}: alpha {r.alpha:.2f}")
    if st and s is not None:
        ax.plot(s, st["k0_mpa"] + st["a_mpa"] * np.clip(s / st["sigma0_mpa"] - 1, 0, None) ** st["alpha"],
                color="black", linestyle="--", label=fd.figure.get("study").get("label", "study"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("sigma_yy [MPa]")
    ax.set_ylabel("K [MPa]")


def _draw_mohr(fd: FigureData, ax) -> None:
    circ, env = fd.frames["circles"], fd.frames["envelopes"]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    t = np.linspace(0, np.pi, 90)
    smax = 0.0
    for k, (cyc, g) in enumerate(circ.groupby("cycle")):
        col = colours[k % len(colours)]
        for r in g.itertuples():
            ax.plot(r.centre_mpa + r.radius_mpa * np.cos(t), r.radius_mpa * np.sin(t), color=col, linewidth=0.5)
            smax = max(smax, r.centre_mpa + r.radius_mpa)
        e = env[env.cycle == cyc]
        if not e.empty and e.mu_m.iloc[0] is not None and not pd.isna(e.mu_m.iloc[0]):
            mu, c = float(e.mu_m.iloc[0]), float(e.cohesion_mpa.iloc[0])
            s = np.array([0, smax])
            ax.plot(s, c + mu * s, color=col, linewidth=1.8, label=f"cycle {cyc}: mu_M {mu:.3f}, c {c:.1f} MPa")
    ax.plot([0, smax], [0, 0.5 * smax], color="black", linestyle="--", label="study: mu_M ~ 0.5 (c = 0)")
    ax.set_xlabel("sigma [MPa]")
    ax.set_ylabel("tau [MPa]")
    ax.set_aspect("equal", adjustable="datalim")


def _draw_phi_min(fd: FigureData, ax) -> None:
    pts = fd.frames["points"]
    for name, g in pts.groupby("series", sort=False):
        line = ax.errorbar(g["mu"], g["mean"], yerr=g["std"].fillna(0), marker="o", capsize=3,
                           label=f"granlab, {name}")
        ax.plot(g["mu"], g["study"], marker="x", linestyle="--", color=line[0].get_color(),
                label=f"study, {name}")
    ax.set_xlabel("mu")
    ax.set_ylabel("phi_min [deg]")


def _draw_angles(fd: FigureData, ax) -> None:
    d = fd.frames["density"]
    for name, g in d.groupby("series", sort=False):
        ax.step(g["angle_deg"], g["density_per_deg"], where="mid", label=name,
                linestyle="--" if "deposit" in name else "-")
    ax.set_xlabel("contact angle from the vertical [deg]")
    ax.set_ylabel("probability density [1/deg]")


def _draw_states(fd: FigureData, ax) -> None:
    c = fd.frames["curves"]
    for name, g in c.groupby("series", sort=False):
        ax.plot(g["idx"], g["value"], linewidth=0.8, label=name)
    ax.set_xlabel("state number")
    ax.set_ylabel(_label(fd.figure.get("y")))


def _draw_theory(fd: FigureData, ax) -> None:
    p = fd.frames["points"]
    ax.errorbar(p["mu"], p["mean"], yerr=p["std"].fillna(0), marker="o", capsize=3, label="granlab, simulated")
    ax.plot(p["mu"], p["theory"], marker="s", label="Eq. 9 on granlab's P(phi), one fitted phi_min")
    if "theory_study_phi_min" in p:
        ax.plot(p["mu"], p["theory_study_phi_min"], marker="^", linestyle="--",
                label="Eq. 9 on granlab's P(phi) with the study's phi_min (Table II)")
    ax.plot([p["mu"].min(), p["mu"].max()], [p["mu"].min(), p["mu"].max()], color="grey", linestyle=":",
            label="mu_M = mu")
    ax.set_xlabel("mu")
    ax.set_ylabel("mu_M")


def _draw_overlaps(fd: FigureData, ax) -> None:
    d = fd.frames["density"]
    for name, g in d.groupby("series", sort=False):
        ax.step(g["overlap"], g["density"], where="mid", label=name)
    ax.axvline(0.02, color="black", linestyle="--", label="study: bulk below 2%")
    ax.axvline(0.08, color="black", linestyle=":", label="study: rare up to 8% (delta 0.7)")
    ax.set_yscale("log")
    ax.set_xlabel("xi / (R_i + R_j)")
    ax.set_ylabel("probability density")


def _draw_packing(fd: FigureData, ax, data: Data) -> None:
    j = fd.frames.get("job")
    snap = data.snapshots.get(int(j.job_id.iloc[0])) if j is not None else None
    if snap is None:
        return
    cols = np.where(snap.group == 0, "#c9a227", "#9a9a9a")
    patches = [Circle((x, y), r) for (x, y), r in zip(snap.positions, snap.radii)]
    ax.add_collection(PatchCollection(patches, facecolor=cols, edgecolor="none"))
    xc = snap.width / 2
    ax.axvline(xc, color="black", linewidth=0.8)
    ax.set_xlim(0, snap.width)
    ax.set_ylim(float(snap.positions[:, 1].min() - 1), float(snap.positions[:, 1].max() + 1))
    ax.set_aspect("equal")
    ax.set_xlabel("x [Rmax]")
    ax.set_ylabel("y [Rmax]")
    fd.notes.append(f"{len(snap.radii)} grains drawn (pistons grey), {int((snap.group == 0).sum())} in the sample")


def draw(fd: FigureData, data: Data, png_path: Optional[str] = None) -> Optional[str]:
    """The figure as inline HTML (SVG; a packing, thousands of circles, as an embedded PNG),
    and as a PNG at ``png_path`` if given."""
    kind = fd.figure.kind
    size = (5, 8) if kind == "packing" else (7.5, 4.6)
    fig, ax = plt.subplots(figsize=size)
    if kind == "packing":
        _draw_packing(fd, ax, data)
    else:
        {"axis": _draw_axis, "per_cycle": _draw_per_cycle, "k_curve": _draw_k_curve, "mohr": _draw_mohr, "phi_min": _draw_phi_min,
         "angles": _draw_angles, "states": _draw_states, "theory": _draw_theory,
         "overlaps": _draw_overlaps}[kind](fd, ax)
    if ax.has_data():
        handles, labels = ax.get_legend_handles_labels()
        if labels:
            ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
        ax.set_title(fd.figure.title, fontsize=9)
        if png_path:
            fig.savefig(png_path, format="png", dpi=90, bbox_inches="tight")
        if kind == "packing":
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=150, bbox_inches="tight")
            plt.close(fig)
            return f'<img alt="{html.escape(fd.figure.title)}" src="data:image/png;base64,' + \
                base64.b64encode(buf.getvalue()).decode("ascii") + '">'
        return _svg(fig)
    plt.close(fig)
    return None


def cost_table(data: Data) -> pd.DataFrame:
    """CPU of the finished jobs per kind (rotation, disks or clumps, delta): worker time, one core per worker."""
    j = data.jobs[data.jobs.status == "done"].drop_duplicates("job_id").copy()
    if j.empty:
        return pd.DataFrame(columns=["box_rmax", "sample_grains", "rotation", "grains_are", "delta", "jobs", "median_core_h",
                                     "total_core_h"])
    j["grains_are"] = np.where(j.angularity > 0, "clumps", "disks")
    grains = {int(k[0]): v.get("grains") for k, v in data.state_rows.items() if k[1] == 0}
    j["grains"] = [grains.get(int(i)) for i in j.job_id]  # the sample's
    rows = []
    for (rot, kind, d), g in j.groupby(["rotation", "grains_are", "polydispersity"]):
        rows.append({"box_rmax": data.programme.box, "sample_grains": int(np.nanmedian(g.grains.astype(float)))
                     if g.grains.notna().any() else None, "rotation": "on" if rot else "off", "grains_are": kind,
                     "delta": d, "jobs": len(g), "median_core_h": round(float(g.wall_s.median()) / 3600, 4),
                     "total_core_h": round(float(g.wall_s.sum()) / 3600, 3)})
    return pd.DataFrame(rows)


def _git_commit() -> str:
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        return subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:12px;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 6px;
vertical-align:top}th{background:#f3f3f3}.agrees{background:#e5f5e0}.differs{background:#fde0dd}
.nodata{background:#eee}.fig{margin:2em 0;border-top:1px solid #ddd;padding-top:1em}.prov{font-size:11px;color:#555}
.missing{color:#a33;font-size:12px}svg{max-width:100%;height:auto}"""


def build(data: Data, out_dir: str, command: str = "") -> str:
    """Writes OUT_DIR/report.html, claims.csv and claims.md, cost.csv and cost.md, data/FIG-FRAME.csv and
    figures/FIG.png (a table figure: FIG.md);
    returns the HTML's path."""
    p = data.programme
    for sub in ("data", "figures"):
        os.makedirs(os.path.join(out_dir, sub), exist_ok=True)
    claims = claims_table(data)
    claims.to_csv(os.path.join(out_dir, "claims.csv"), index=False)
    with open(os.path.join(out_dir, "claims.md"), "w", encoding="utf-8") as fh:
        fh.write(_table_md(claims.drop(columns=["box_rmax"])))
    parts: List[str] = []
    jobs = data.jobs.drop_duplicates("job_id")
    counts = jobs.status.value_counts().to_dict()
    done = jobs[jobs.status == "done"]
    cpu_h = float(done.wall_s.sum()) / 3600
    parts.append(f"<h1>{html.escape(p.title or p.name)}</h1>")
    parts.append("<p>" + html.escape(
        f"Programme {p.name} ({p.path}) at a {p.box:g} x {p.box * p.aspect:g} Rmax box (the study's: "
        f"{p.study_box:g} x {p.study_box * p.aspect:g}). Jobs: {len(jobs)} ("
        + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) + f"); CPU of the finished jobs "
        f"{cpu_h:.2f} core-hours (worker time, one core per worker). Code versions: "
        f"{', '.join(sorted(set(jobs.code_version)))}. Report built by {command or 'granlab-programme'} "
        f"at commit {_git_commit()} on {cpu_model()}.") + "</p>")
    parts.append("<h2>Claims</h2><p>Each stated number or finding of the study beside granlab's. A number "
                 "agrees when it is within two seed spreads (standard deviation over seeds) or the study's own "
                 "tolerance; a trend when the slope is over two standard errors in the stated direction.</p>")
    parts.append(_table_html(claims, verdict_col="verdict"))
    cost = cost_table(data)
    cost.to_csv(os.path.join(out_dir, "cost.csv"), index=False)
    with open(os.path.join(out_dir, "cost.md"), "w", encoding="utf-8") as fh:
        fh.write(_table_md(cost))
    parts.append("<h2>Cost</h2><p>" + html.escape(f"CPU of the finished jobs per kind on {cpu_model()} (worker "
                                                 "time: one core per worker).") + "</p>")
    parts.append(_table_html(cost))
    for f in p.figures:
        fd = figure_data(data, f)
        for name, frame in fd.frames.items():
            frame.to_csv(os.path.join(out_dir, "data", f"{f.id}-{name}.csv"), index=False)
        svg = (sensitivity_html(fd) if f.kind == "sensitivity"
               else draw(fd, data, os.path.join(out_dir, "figures", f"{f.id}.png")))
        if f.kind == "sensitivity" and "table" in fd.frames:
            with open(os.path.join(out_dir, "figures", f"{f.id}.md"), "w", encoding="utf-8") as fh:
                fh.write(_table_md(_sensitivity_frame(fd.frames["table"])))
        prov = provenance(data, fd.jobs)
        parts.append(f'<div class="fig" id="{html.escape(f.id)}"><h3>{html.escape(f.title)}</h3>')
        parts.append(svg if svg else '<p class="missing">No finished job for this figure yet: nothing to draw.</p>')
        st = (f.get("study") or {}).get("text")
        if st:
            parts.append(f"<p>Study: {html.escape(st)}</p>")
        for n in fd.notes:
            parts.append(f"<p>{html.escape(n)}</p>")
        if fd.missing:
            parts.append('<p class="missing">Missing: ' + "; ".join(html.escape(m) for m in fd.missing[:20])
                         + (f"; and {len(fd.missing) - 20} more" if len(fd.missing) > 20 else "") + "</p>")
        links = ", ".join(f'<a href="data/{html.escape(f.id)}-{html.escape(n)}.csv">{html.escape(n)}.csv</a>'
                          for n in fd.frames)
        parts.append('<p class="prov">' + html.escape(
            f"{prov['jobs']} jobs, box {prov['box']:g} Rmax, seeds {prov['seeds']}, cycles {prov['cycles']}, "
            f"CPU {prov['cpu_s'] / 3600:.2f} core-hours, code {', '.join(prov['code_versions'])}, scene hashes "
            + (", ".join(h[:12] for h in prov['scene_hashes'][:6])
               + (f" and {len(prov['scene_hashes']) - 6} more" if len(prov['scene_hashes']) > 6 else "")))
            + f". Data: {links}</p></div>")
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(p.name)} W{p.box:g}</title>"
           f"<style>{CSS}</style></head><body>" + "\n".join(parts) + "</body></html>")
    path = os.path.join(out_dir, "report.html")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(doc)
    return path


def _sensitivity_frame(t: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({
        "choice": t.choice, "what": t.what, "mu": t.mu, "rotation": t.rotation, "seeds": t.seeds,
        "d mu_M": [f"{a:+.4f} +- {b:.4f}" for a, b in zip(t.d_mu_m, t.d_mu_m_spread)],
        "d Z": [f"{a:+.3f} +- {b:.3f}" for a, b in zip(t.d_z, t.d_z_spread)],
        "d porosity": [f"{a:+.4f} +- {b:.4f}" for a, b in zip(t.d_porosity, t.d_porosity_spread)],
        "d K_final [MPa]": [f"{a:+.0f} +- {b:.0f}" for a, b in zip(t.d_k_mpa, t.d_k_mpa_spread)],
        "d mean overlap": [f"{a:+.4f} +- {b:.4f}" for a, b in zip(t.d_overlap, t.d_overlap_spread)],
        "reference mu_M / Z / porosity": [f"{a:.3f} / {b:.2f} / {c:.4f}" for a, b, c in
                                          zip(t.mu_m_ref, t.coordination_ref, t.porosity_ref)],
    }) if not t.empty else pd.DataFrame()


def sensitivity_html(fd: FigureData) -> Optional[str]:
    t = fd.frames.get("table")
    if t is None or t.empty:
        return None
    return _table_html(_sensitivity_frame(t))


def _table_md(df: pd.DataFrame) -> str:
    cell = lambda x: str(x).replace("|", "\\|").replace("\n", " ")
    lines = ["| " + " | ".join(cell(c) for c in df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _table_html(df: pd.DataFrame, verdict_col: str = "") -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    rows = []
    for r in df.itertuples(index=False):
        cls = ""
        if verdict_col:
            v = getattr(r, verdict_col)
            cls = {"agrees": "agrees", "differs": "differs"}.get(v, "nodata")
        rows.append(f'<tr class="{cls}">' + "".join(f"<td>{html.escape(str(x))}</td>" for x in r) + "</tr>")
    return f"<table><tr>{head}</tr>" + "".join(rows) + "</table>"
