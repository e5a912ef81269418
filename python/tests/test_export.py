"""`granlab export --vtk / --lammps`, read back by independent readers: VTK's
own XML reader (python3-vtk9, what ParaView uses) and LAMMPS's read_dump,
and checked against the rows the files were made from (the store's, or a
`granlab-worker run --json` file's)."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

vtk = pytest.importorskip("vtk", reason="python3-vtk9 (VTK's reader) is not installed")
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402

from conftest import bin_dir  # noqa: E402

SMALL = {"width_rmax": 12, "height_rmax": 30, "polydispersity": 0.5, "mu": 0.5, "seed": 3, "cycles": 1,
         "strain_step": 0.01, "eps_max": 0.03}


def read_vtp(path: Path):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    assert r.GetErrorCode() == 0, path
    return r.GetOutput()


def arr(data, name):
    a = data.GetArray(name)
    assert a is not None, f"no array {name}"
    return vtk_to_numpy(a)


def pvd_entries(path: Path):
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(int(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def run_rows(tmp: Path, scene: dict, name: str, *flags) -> Path:
    (tmp / f"{name}.json").write_text(json.dumps(scene))
    out = tmp / f"{name}.jsonl"
    with open(out, "w") as f:
        subprocess.run([str(bin_dir() / "granlab-worker"), "run", "--json", *flags, str(tmp / f"{name}.json")],
                       stdout=f, stderr=subprocess.DEVNULL, check=True, timeout=300)
    return out


def snapshot_rows(path: Path):
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    return [r for r in rows if r["type"] == "snapshot"], {r["index"]: r for r in rows if r["type"] == "state"}


def check_vtk_against_row(d: Path, row: dict, state: dict):
    """One exported state against its snapshot row, in SI units."""
    L, F = row["length_unit_m"], row["force_unit_n"]
    idx = row["index"]
    g = read_vtp(d / f"grains_{idx:06d}.vtp")
    n = len(row["x"])
    assert g.GetNumberOfPoints() == n and g.GetNumberOfVerts() == n
    pts = vtk_to_numpy(g.GetPoints().GetData())
    np.testing.assert_allclose(pts[:, 0], np.array(row["x"]) * L, rtol=1e-8)
    np.testing.assert_allclose(pts[:, 1], np.array(row["y"]) * L, rtol=1e-8)
    assert np.all(pts[:, 2] == 0)
    pd_ = g.GetPointData()
    np.testing.assert_allclose(arr(pd_, "radius"), np.array(row["r"]) * L, rtol=1e-8)
    np.testing.assert_array_equal(arr(pd_, "group"), row["group"])
    vel = arr(pd_, "velocity")
    np.testing.assert_allclose(vel[:, 0], row["vx"], rtol=1e-6, atol=0)
    np.testing.assert_allclose(vel[:, 1], row["vy"], rtol=1e-6, atol=0)
    np.testing.assert_allclose(arr(pd_, "spin"), row["spin"], rtol=1e-6, atol=0)
    ppb = row["particles_per_body"]
    group = np.array(row["group"])
    body = arr(pd_, "body")
    sample = group == 0
    np.testing.assert_array_equal(body[sample], np.arange(n)[sample] // ppb)
    np.testing.assert_array_equal(body[group == 1], -1)
    np.testing.assert_array_equal(body[group == 2], -2)
    np.testing.assert_array_equal(arr(pd_, "coordination")[sample], np.array(row["grain_contacts"])[body[sample]])
    np.testing.assert_array_equal(arr(pd_, "rattler")[sample], np.array(row["grain_rattler"])[body[sample]])
    fd = g.GetFieldData()
    assert arr(fd, "state")[0] == idx and arr(fd, "cycle")[0] == row["cycle"]
    assert math.isclose(arr(fd, "eps_yy")[0], state["eps_yy"], rel_tol=1e-8, abs_tol=1e-15)
    assert math.isclose(arr(fd, "sigma_yy_mpa")[0], state["sigma_yy_mpa"], rel_tol=1e-8, abs_tol=1e-12)

    c = read_vtp(d / f"contacts_{idx:06d}.vtp")
    m = len(row["ci"])
    assert c.GetNumberOfLines() == m and c.GetNumberOfPoints() == 2 * m
    cd = c.GetCellData()
    np.testing.assert_array_equal(arr(cd, "i"), row["ci"])
    np.testing.assert_array_equal(arr(cd, "j"), row["cj"])
    np.testing.assert_allclose(arr(cd, "fn"), np.array(row["fn"]) * F, rtol=1e-8)
    np.testing.assert_allclose(arr(cd, "ft"), np.array(row["ft"]) * F, rtol=1e-8)
    np.testing.assert_array_equal(arr(cd, "sliding"), row["sliding"])
    ci, cj = np.array(row["ci"], dtype=int), np.array(row["cj"], dtype=int)
    np.testing.assert_array_equal(arr(cd, "kind"), ((group[ci] != 0) | (group[cj] != 0)).astype(int))
    # Each line runs from i's centre to j's image beside it: its length is
    # R_i + R_j - overlap, across the periodic side too, and the normal and
    # the branch are along it.
    p = vtk_to_numpy(c.GetPoints().GetData()).reshape(m, 2, 3)
    seg = p[:, 1, :2] - p[:, 0, :2]
    r = np.array(row["r"]) * L
    overlap = np.array(row["overlap"]) * L
    np.testing.assert_allclose(np.hypot(seg[:, 0], seg[:, 1]), r[ci] + r[cj] - overlap, rtol=1e-6)
    # The files' 9 digits of coordinates up to 100 Rmax: 1e-7 Rmax.
    np.testing.assert_allclose(arr(cd, "branch")[:, :2], seg, rtol=1e-6, atol=1e-7 * L)
    normal = arr(cd, "normal")[:, :2]
    np.testing.assert_allclose(normal * np.hypot(seg[:, 0], seg[:, 1])[:, None], seg, rtol=1e-6, atol=1e-7 * L)
    return np.abs(np.array(row["x"])[cj] - np.array(row["x"])[ci]) * L > 0.5 * row["width"] * L


def test_a_jobs_snapshots_open_in_vtks_reader_with_the_stores_values(server, finished_sweep, tmp_path):
    job = finished_sweep.jobs()[0]
    r = server.cli("export", "--job", str(job.id), "--vtk", str(tmp_path / "vtk"))
    assert r.returncode == 0, r.stderr
    assert "wrote" in r.stderr and str(tmp_path / "vtk") in r.stdout
    heads = job.snapshots()
    entries = pvd_entries(tmp_path / "vtk" / "grains.pvd")
    assert [t for t, _ in entries] == list(heads["index"])
    assert [t for t, _ in pvd_entries(tmp_path / "vtk" / "contacts.pvd")] == list(heads["index"])
    for idx in heads["index"]:
        row = job.rows("snapshot", int(idx))[0]
        state = job.rows("state", int(idx))[0]
        check_vtk_against_row(tmp_path / "vtk", row, state)


@pytest.mark.parametrize("name,extra", [("clumps", {"angularity": 0.62}), ("rotating", {"rotation": True})])
def test_a_run_files_snapshots_export_with_bodies_spins_and_periodic_contacts(tmp_path, name, extra):
    rows = run_rows(tmp_path, {**SMALL, **extra}, name)
    r = subprocess.run([str(bin_dir() / "granlab"), "export", "--run", str(rows), "--vtk", str(tmp_path / "v")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    snaps, states = snapshot_rows(rows)
    assert [t for t, _ in pvd_entries(tmp_path / "v" / "grains.pvd")] == [s["index"] for s in snaps]
    across = 0
    spinning = 0
    for s in snaps:
        across += int(np.sum(check_vtk_against_row(tmp_path / "v", s, states[s["index"]])))
        spinning += int(np.sum(np.array(s["spin"]) != 0))
    assert across > 0, "no contact crosses the periodic side: the image check proved nothing"
    assert spinning > 0, "rotating grains should spin after loading"
    if name == "clumps":
        assert snaps[0]["particles_per_body"] == 3


def test_lammps_reads_the_grains_dump_back(tmp_path):
    lmp = shutil.which("lmp")
    if not lmp:
        pytest.skip("LAMMPS (lmp) is not installed")
    rows = run_rows(tmp_path, {**SMALL, "rotation": True}, "disks")
    r = subprocess.run([str(bin_dir() / "granlab"), "export", "--run", str(rows), "--lammps", str(tmp_path / "l")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    snaps, states = snapshot_rows(rows)
    s = snaps[1]  # the final loading state
    L = s["length_unit_m"]
    n = len(s["x"])
    script = tmp_path / "in.read"
    script.write_text(f"""units si
dimension 2
atom_style sphere
boundary p f p
region box block 0 1 0 1 -1 1
create_box 3 box
read_dump {tmp_path / 'l' / 'grains.dump'} {s['index']} x y vx vy box yes add yes
write_dump all custom {tmp_path / 'back.dump'} id type x y vx vy modify sort id format float %.12g
""")
    out = subprocess.run([lmp, "-in", str(script), "-log", "none", "-screen", "none"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    lines = (tmp_path / "back.dump").read_text().splitlines()
    assert int(lines[3]) == n
    start = lines.index("ITEM: ATOMS id type x y vx vy") + 1
    back = np.array([[float(v) for v in line.split()] for line in lines[start:start + n]])
    np.testing.assert_array_equal(back[:, 0], np.arange(1, n + 1))
    np.testing.assert_array_equal(back[:, 1], np.array(s["group"]) + 1)
    np.testing.assert_allclose(back[:, 2], np.array(s["x"]) * L, rtol=1e-8)
    np.testing.assert_allclose(back[:, 3], np.array(s["y"]) * L, rtol=1e-8)
    np.testing.assert_allclose(back[:, 4], s["vx"], rtol=1e-6)
    np.testing.assert_allclose(back[:, 5], s["vy"], rtol=1e-6)
    # The dump local: one entry per contact, ids one-based.
    local = (tmp_path / "l" / "contacts.dump").read_text().split("ITEM: TIMESTEP\n")[1:]
    assert len(local) == len(snaps)
    frame = local[1].splitlines()
    assert int(frame[0]) == s["index"] and int(frame[2]) == len(s["ci"])
    entries = np.array([[float(v) for v in line.split()] for line in frame[8:]])
    np.testing.assert_array_equal(entries[:, 0], np.array(s["ci"]) + 1)
    np.testing.assert_array_equal(entries[:, 1], np.array(s["cj"]) + 1)
    np.testing.assert_allclose(entries[:, 2], np.array(s["fn"]) * s["force_unit_n"], rtol=1e-8)
    csv = (tmp_path / "l" / "states.csv").read_text().splitlines()
    assert csv[0] == "timestep,cycle,label,eps_yy,sigma_yy_mpa" and len(csv) == len(snaps) + 1
    assert csv[2].startswith(f"{s['index']},{s['cycle']},final_load,")


def test_export_errors_name_what_is_wrong_and_leave_nothing_behind(tmp_path):
    granlab = str(bin_dir() / "granlab")

    def export(*args):
        return subprocess.run([granlab, "export", *args], capture_output=True, text=True, timeout=120)

    bare = run_rows(tmp_path, SMALL, "bare", "--no-snapshots")
    r = export("--run", str(bare), "--vtk", str(tmp_path / "a"))
    assert r.returncode == 1 and "has no snapshot" in r.stderr
    full = run_rows(tmp_path, SMALL, "full")
    snaps, _ = snapshot_rows(full)
    r = export("--run", str(full), "--states", "1", "--vtk", str(tmp_path / "a"))
    assert r.returncode == 1 and "no snapshot of state 1" in r.stderr
    assert f"{snaps[0]['index']}, {snaps[1]['index']}" in r.stderr
    # A row of an older worker (format 1) cannot be exported; the error names its state.
    old = tmp_path / "old.jsonl"
    lines = []
    for line in full.read_text().splitlines():
        row = json.loads(line)
        if row["type"] == "snapshot":
            for k in ("format", "vx", "vy", "spin", "grain_contacts", "grain_rattler", "overlap", "sliding"):
                row.pop(k)
        lines.append(json.dumps(row))
    old.write_text("\n".join(lines) + "\n")
    r = export("--run", str(old), "--vtk", str(tmp_path / "a"))
    assert r.returncode == 1 and f"state {snaps[0]['index']}" in r.stderr and "format 1" in r.stderr
    # Directories: not empty, not writable; none is left half-written.
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "keep.txt").write_text("mine")
    r = export("--run", str(full), "--vtk", str(tmp_path / "busy"))
    assert r.returncode == 2 and "is not empty" in r.stderr
    assert [p.name for p in (tmp_path / "busy").iterdir()] == ["keep.txt"]
    r = export("--run", str(full), "--lammps", str(tmp_path / "missing" / "deeper"))
    assert r.returncode == 2 and "--lammps" in r.stderr and "is not a directory" in r.stderr
    # /proc takes no new directory, even from root (CI runs as root).
    r = export("--run", str(full), "--vtk", "/proc/granlab-export-test")
    assert r.returncode == 2 and "cannot create a directory in '/proc'" in r.stderr
    assert not [p for p in tmp_path.rglob("*partial*")], "a half-written export was left behind"
    assert not (tmp_path / "a").exists()
    r = export("--sweep", "1", "--vtk", str(tmp_path / "a"))
    assert r.returncode == 2 and "one job's snapshots" in r.stderr
