#!/usr/bin/env python3
"""Synthetic stand-in for granlab's jammed layout (self-test of the LAMMPS side).

A jittered, slightly compressed triangular lattice of mildly polydisperse
disks, bottom/top rows marked as frozen pistons, written in the format of
`granlab-bench --export-layout` (see layout.py). Material constants are the
bench's (quartz, mu = 0.3); dt is a placeholder that the replay tool
(layout_replay.cc) replaces by granlab's own dt for the layout.
"""
import argparse
import math
import random


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--nx", type=int, default=32, help="disks per row (x, periodic)")
    ap.add_argument("--ny", type=int, default=32, help="rows (y)")
    ap.add_argument("--r0", type=float, default=0.25e-3, help="mean radius, m")
    ap.add_argument("--poly", type=float, default=0.03, help="radius spread (uniform +-poly)")
    ap.add_argument("--squeeze", type=float, default=0.015, help="lattice compression: a = 2 r0 (1 - squeeze)")
    ap.add_argument("--jitter", type=float, default=0.002, help="position jitter / a")
    ap.add_argument("--piston-rows", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dt", type=float, default=2e-8)
    ap.add_argument("--rotation", type=int, default=0)
    ap.add_argument("-o", "--out", required=True)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    sp = 2.0 * a.r0 * (1.0 - a.squeeze)
    w = a.nx * sp
    h = sp * math.sqrt(3.0) / 2.0
    with open(a.out, "w") as o:
        o.write("# synthetic layout (gen_synthetic.py): x y r group (0 sample, 1 bottom piston, 2 top piston), SI units\n")
        o.write("# width %.17g dt %.17g kn %.17g ks %.17g mu %.17g rho %.17g rotation %d\n"
                % (w, a.dt, 191.30e9, 183.32e9, 0.3, 2650.0, a.rotation))
        for j in range(a.ny):
            grp = 1 if j < a.piston_rows else (2 if j >= a.ny - a.piston_rows else 0)
            for i in range(a.nx):
                x = (i + 0.5 * (j % 2)) * sp + rng.uniform(-1, 1) * a.jitter * sp
                y = (j + 0.5) * h + rng.uniform(-1, 1) * a.jitter * sp
                r = a.r0 * (1.0 + rng.uniform(-1, 1) * a.poly)
                x -= math.floor(x / w) * w
                o.write("%.17g %.17g %.17g %d\n" % (x, y, r, grp))


if __name__ == "__main__":
    main()
