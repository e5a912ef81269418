#!/usr/bin/env python3
"""A force-chain picture of one exported state, drawn from the files
`granlab export --vtk DIR` wrote, read with VTK's own reader (python3-vtk9),
as ParaView would read them: grains as disks (grey, rattlers light), contacts
as segments from centre to centre with their width proportional to f_n,
sliding contacts red.

    granlab export --job 4 --states 40 --vtk job4-vtk
    /usr/bin/python3 examples/render_export.py job4-vtk --state 40 --out forces.png
"""

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import vtk  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402


def read(path: Path):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    if r.GetErrorCode():
        sys.exit(f"render_export: cannot read {path}")
    return r.GetOutput()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", type=Path, help="a directory written by granlab export --vtk")
    ap.add_argument("--state", type=int, help="the state index (default: the last in grains.pvd)")
    ap.add_argument("--out", default="forces.png")
    ap.add_argument("--width-px", type=int, default=900)
    a = ap.parse_args()
    if a.state is None:
        steps = sorted(int(p.stem.split("_")[1]) for p in a.dir.glob("grains_*.vtp"))
        if not steps:
            sys.exit(f"render_export: no grains_*.vtp in {a.dir}")
        a.state = steps[-1]
    g = read(a.dir / f"grains_{a.state:06d}.vtp")
    c = read(a.dir / f"contacts_{a.state:06d}.vtp")
    pts = vtk_to_numpy(g.GetPoints().GetData())[:, :2]
    radius = vtk_to_numpy(g.GetPointData().GetArray("radius"))
    group = vtk_to_numpy(g.GetPointData().GetArray("group"))
    rattler = vtk_to_numpy(g.GetPointData().GetArray("rattler"))
    fd = g.GetFieldData()
    width = fd.GetArray("width_m").GetValue(0)
    eps = fd.GetArray("eps_yy").GetValue(0)
    sigma = fd.GetArray("sigma_yy_mpa").GetValue(0)
    seg = vtk_to_numpy(c.GetPoints().GetData())[:, :2].reshape(-1, 2, 2)
    fn = vtk_to_numpy(c.GetCellData().GetArray("fn"))
    sliding = vtk_to_numpy(c.GetCellData().GetArray("sliding"))

    rmax = radius.max()
    ymin, ymax = (pts[:, 1] - radius).min(), (pts[:, 1] + radius).max()
    aspect = (ymax - ymin) / width
    fig, ax = plt.subplots(figsize=(a.width_px / 100, a.width_px / 100 * aspect * 0.92), dpi=100)
    colours = np.where(group != 0, "#9e9e9e", np.where(rattler == 1, "#eeeeee", "#d0d7e1"))
    ax.add_collection(PatchCollection([Circle(p, r) for p, r in zip(pts, radius)], facecolors=colours,
                                      edgecolors="#8a94a3", linewidths=0.2))
    # A contact across the periodic side ends beyond the cell: draw it at both ends.
    shifted = [seg]
    for s in (-width, width):
        off = seg.copy()
        off[:, :, 0] += s
        shifted.append(off)
    lines = np.concatenate(shifted)
    force = np.tile(fn, 3)
    slide = np.tile(sliding, 3)
    scale = 3.0 / max(fn.max(), 1e-300)
    ax.add_collection(LineCollection(lines, linewidths=force * scale, colors=np.where(slide == 1, "#d7301f", "black"),
                                     capstyle="round"))
    ax.set_xlim(0, width)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(f"state {a.state}: ε_yy = {eps:.4f}, σ_yy = {sigma:.1f} MPa\n{len(fn)} contacts, width ∝ f_n, "
                 f"red: sliding ({int(sliding.sum())}), light: rattlers", fontsize=9)
    fig.tight_layout()
    fig.savefig(a.out)
    print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
