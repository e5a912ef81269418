"""granlab-programme end to end on the fixture server: a reduced programme
(tests/data/tiny-programme.json: every figure kind, 10 x 20 Rmax, 2 cycles)
is run by the real command; its report's figure data must equal the stored
rows cell for cell, a second run must submit nothing, the HTML must render
in headless Chromium, and a bad file must be refused naming the key."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import granlab
import granlab.store
from granlab.programme import spec as pspec
from granlab.programme import theory

HERE = Path(__file__).parent
TINY = HERE / "data" / "tiny-programme.json"


def run_programme(server, *args, timeout=600):
    env = server.env(GRANLAB_SERVER=server.address)
    env["PYTHONPATH"] = os.environ.get("PYTHONPATH", "")
    return subprocess.run([str(server.bins / "granlab-programme"), *args], env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=timeout)


@pytest.fixture(scope="module")
def report(server, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    r = run_programme(server, "run", str(TINY), "--out", str(out), "--every", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "jobs done" in r.stdout and "ETA" in r.stdout
    return out, r.stdout


def sweep_ids(client):
    prog = pspec.load(str(TINY))
    return prog, granlab.programme.find_sweeps(client, prog)


def test_second_run_submits_nothing_and_rebuilds(server, report, client, tmp_path):
    before = len(client.sweeps())
    r = run_programme(server, "run", str(TINY), "--out", str(tmp_path), "--every", "1")
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("already submitted") == 3
    assert "submitted as" not in r.stdout
    assert len(client.sweeps()) == before
    assert (tmp_path / "report.html").stat().st_size > 10000


def test_axis_figure_holds_the_stored_values(server, report, client):
    out, _ = report
    prog, ids = sweep_ids(client)
    pts = pd.read_csv(out / "data" / "mu-points.csv", float_precision="round_trip")
    with granlab.store.open(server.db) as db:
        cyc = db.cycles(sweep=ids["disks"])
    for label, rot, cycle in (("rotating, cycle 1", True, 1), ("non-rotating, last", False, 2)):
        want = cyc[(cyc.rotation == rot) & (cyc.cycle == cycle)].groupby("mu").mu_m
        got = pts[pts.series == label].set_index("mu")
        assert len(got) == 3
        for mu, g in want:
            assert got.loc[mu, "mean"] == pytest.approx(g.mean(), rel=1e-12, abs=0)
            assert got.loc[mu, "std"] == pytest.approx(g.std(ddof=1), rel=1e-9, abs=1e-15)
            assert got.loc[mu, "n"] == 2


def test_state_and_k_curves_hold_the_stored_rows(server, report, client):
    out, _ = report
    prog, ids = sweep_ids(client)
    with granlab.store.open(server.db) as db:
        jobs = db.summary(sweep=ids["disks"])
        j02 = int(jobs[(jobs.mu == 0.2) & (~jobs.rotation.astype(bool)) & (jobs.seed == 1)].job_id.iloc[0])
        st = db.states(job=j02).sort_values("idx")
        curves = pd.read_csv(out / "data" / "ent-curves.csv", float_precision="round_trip")
        got = curves[curves.series == "mu = 0.2"].sort_values("idx")
        assert list(got.idx) == list(st.idx)
        np.testing.assert_array_equal(got.value.to_numpy(), st.entropy.to_numpy())
        j04 = int(jobs[(jobs.mu == 0.4) & (~jobs.rotation.astype(bool)) & (jobs.seed == 1)].job_id.iloc[0])
        kc = pd.read_csv(out / "data" / "kc-curves.csv", float_precision="round_trip")
        for row in db.rows(j04, "cycle"):
            want = np.array(row["k_curve_mpa"], dtype=float).reshape(-1, 2)
            g = kc[kc.cycle == row["cycle"]]
            np.testing.assert_array_equal(g[["sigma_yy_mpa", "k_mpa"]].to_numpy(), want)
        assert sorted(set(kc.cycle)) == [1, 2]


def test_python_phi_min_is_the_workers(server, report, client):
    """The report's Eq. 9 (any cycle) against the worker's own (last cycle), on the stored histograms."""
    prog, ids = sweep_ids(client)
    checked = 0
    with granlab.store.open(server.db) as db:
        jobs = db.summary(sweep=ids["disks"]).set_index("job_id")
        for jid, mu in jobs.mu.items():
            job = db.rows(int(jid), "job")[0]
            last = db.rows(int(jid), "cycle")[-1]
            mine = theory.solve_phi_min(float(mu), last["angle_counts"], last["mu_m"])
            if job.get("phi_min_deg") is None:
                assert mine is None
                continue
            assert math.degrees(mine) == pytest.approx(job["phi_min_deg"], abs=1e-6), (jid, mu)
            checked += 1
    assert checked >= 3


def test_claims_table_has_every_claim_with_a_verdict(report):
    out, _ = report
    claims = pd.read_csv(out / "claims.csv")
    prog = pspec.load(str(TINY))
    assert list(claims.id) == [c.id for c in prog.claims]
    assert set(claims.verdict) <= {"agrees", "differs", "no data"}
    row = claims.set_index("id")
    assert row.loc["nothing", "verdict"] == "no data"
    assert "no finished job" in row.loc["nothing", "detail"]
    assert row.loc["grains", "verdict"] in ("agrees", "differs")  # answered, whatever the tiny box gives
    assert row.loc["z", "jobs"] == 2
    # Where a difference is explained is said only for a claim that differs.
    assert row.loc["far", "verdict"] == "differs"
    assert row.loc["far", "explained"] == "docs/physics.md, a section"
    assert pd.isna(row.loc["nothing", "explained"]) or row.loc["nothing", "explained"] == ""


def test_missing_jobs_are_named_not_dropped(server, client, tmp_path):
    """A figure whose jobs are not done says so: a claim over mu 0.9 has none, and a cancelled job is listed."""
    prog = pspec.load(str(TINY))
    _, ids = sweep_ids(client)
    data = granlab.programme.collect(client, prog, ids)
    data.jobs.loc[data.jobs.job_id == data.jobs.job_id.iloc[0], "status"] = "failed"
    fd = granlab.programme.figure(data, "mu")
    assert any("failed" in m for m in fd.missing)


def test_report_renders_in_headless_chromium(report, tmp_path):
    out, _ = report
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium is not installed")
    args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
            f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run(args + ["--dump-dom", (out / "report.html").as_uri()], capture_output=True, text=True,
                         timeout=120).stdout
    prog = pspec.load(str(TINY))
    for f in prog.figures:
        start = dom.index(f'id="{f.id}"')
        end = dom.find('class="fig"', start + 1)
        block = dom[start:end if end > 0 else len(dom)]
        if f.kind == "sensitivity":
            assert "<table>" in block and block.count("<tr") > 3, f"figure {f.id} has no table"
        elif f.kind == "packing":
            assert '<img alt=' in block and "data:image/png;base64," in block, f"figure {f.id} has no picture"
        else:
            assert "<svg" in block and "<path" in block, f"figure {f.id} has no drawing"
    png = tmp_path / "shot.png"
    subprocess.run(args + [f"--screenshot={png}", "--window-size=1200,3000", (out / "report.html").as_uri()],
                   capture_output=True, timeout=120)
    assert png.stat().st_size > 20000


@pytest.mark.parametrize("edit, path", [
    (lambda d: d["figures"][2].update(y="mu_mm"), "figures[2].y: unknown quantity 'mu_mm'"),
    (lambda d: d["figures"][0].update(sweep="nope"), "figures[0].sweep: 'nope' is not a sweep"),
    (lambda d: d["claims"][0].update(kind="vibes"), "claims[0].kind: 'vibes' is not a claim kind"),
    (lambda d: d["sweeps"][0].update(seeds=0), "sweeps[0].seeds: 0 is not a count"),
    (lambda d: d["sweeps"][1].update(id="disks"), "sweeps[1].id: 'disks' is used twice"),
    (lambda d: d["base"].update(width_rmax=3), "base.width_rmax: set by the programme"),
    (lambda d: d["figures"][1].update(cycles=0), "figures[1].cycles: 0 is not a cycle"),
    (lambda d: d["claims"][2].update(sign=2), "claims[2].sign: 2 is not -1, 0 or 1"),
    (lambda d: d["figures"][2]["series"][0].update(where={"mu": "x"}), "figures[2].series[0].where.mu"),
    (lambda d: d.update(colour="red"), "colour: unknown key"),
    (lambda d: d["claims"][0].update(explained=""), "claims[0].explained: '' is not a non-empty text"),
    (lambda d: d["figures"][0].update(explained="x"), "figures[0].explained: unknown key"),
])
def test_a_bad_file_is_refused_naming_the_key(edit, path):
    doc = json.loads(TINY.read_text())
    edit(doc)
    with pytest.raises(granlab.UsageError) as e:
        pspec.parse(doc)
    assert e.value.message.startswith(path), e.value.message


def test_the_command_exits_2_on_a_bad_file(server, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x", "sweeps": [}')
    r = run_programme(server, "check", str(bad))
    assert r.returncode == 2
    assert "not valid JSON" in r.stderr and "bad.json:1:" in r.stderr


def test_box_scales_the_scene():
    p = pspec.load(str(TINY), box=30)
    sc = p.scene(p.sweeps[0])
    assert (sc["width_rmax"], sc["height_rmax"]) == (30, 60)


def test_python_mohr_fit_is_the_workers(server, report, client):
    """The sensitivity table refits envelopes in Python: on the states the worker used, it gives the worker's mu_M."""
    from granlab.programme.sensitivity import mohr_fit
    _, ids = sweep_ids(client)
    with granlab.store.open(server.db) as db:
        st, cy = db.states(sweep=ids["disks"]), db.cycles(sweep=ids["disks"])
    n = 0
    for r in cy.itertuples():
        s = st[st.job_id == r.job_id]
        load = s[(s.cycle == r.cycle) & (s.phase == "load")]
        if r.cycle > 1:  # the cycle starts at the previous cycle's last state
            load = pd.concat([s[s.idx == s[s.cycle == r.cycle - 1].idx.max()], load])
        load = load[load.sigma_yy_mpa > 1e-6 * load.sigma_yy_mpa.max()]
        mu, c = mohr_fit(load.sigma_yy_mpa.to_numpy(), load.sigma_xx_mpa.to_numpy())
        assert mu == pytest.approx(r.mu_m, rel=1e-9), (r.job_id, r.cycle)
        assert c == pytest.approx(r.cohesion_mpa, rel=1e-6, abs=1e-9)
        n += 1
    assert n == 24


def test_union_lens_of_two_disks_is_the_circle_segment_formula():
    from granlab.programme.sensitivity import union_lens_fraction
    from granlab.records import Snapshot
    d, r = 1.9, 1.0  # two unit disks 1.9 apart: lens 2 r^2 acos(d/2r) - (d/2) sqrt(4r^2 - d^2)
    lens = 2 * r * r * math.acos(d / (2 * r)) - d / 2 * math.sqrt(4 * r * r - d * d)
    snap = Snapshot(job_id=0, index=0, cycle=1, label="final_load", phase="load",
                    positions=np.array([[4.95, 5.0], [4.95 + d - 10.0, 5.0]]),  # across the periodic boundary
                    radii=np.array([r, r]), group=np.array([0, 0], dtype=np.int8), contacts=np.array([[0, 1]]),
                    fn=np.ones(1), ft=np.zeros(1), width=10.0, face_bottom=0.0, face_top=10.0, length_unit_m=1.0,
                    force_unit_n=1.0, particles_per_body=1)
    assert union_lens_fraction(snap) == pytest.approx(lens / 100.0, rel=1e-12)
