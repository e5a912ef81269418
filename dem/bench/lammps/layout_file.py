"""granlab's layout files (--export-layout) and the LAMMPS data file made
from one: shared by compare.py and protocol.py."""
import math


def parse_layout(path):
    """(header dict, [(x, y, r, group)]); the header is None when the file has
    no '# width W dt DT ...' line."""
    hdr, grains = None, []
    with open(path) as f:
        for ln in f:
            if ln.startswith("#"):
                toks = ln[1:].split()
                if toks and toks[0] == "width":
                    hdr = {k: float(v) for k, v in zip(toks[0::2], toks[1::2])}
                continue
            if ln.strip():
                x, y, r, g = ln.split()
                grains.append((float(x), float(y), float(r), int(g)))
    return hdr, grains


def missing_key(hdr, keys):
    """The first of keys the header lacks, or None."""
    return next((k for k in keys if k not in hdr), None)


def write_data(path, hdr, grains, margin_rmax, title):
    """atom_style sphere: id type diameter density x y z; type = group + 1;
    the y box margin_rmax * Rmax beyond the outermost grains.

    read_data sets rmass = density * 4/3 pi (diameter/2)^3 also in 2d, which is
    granlab's sphere mass, so density = rho."""
    w = hdr["width"]
    rmax = max(g[2] for g in grains)
    ylo = min(g[1] - g[2] for g in grains) - margin_rmax * rmax
    yhi = max(g[1] + g[2] for g in grains) + margin_rmax * rmax
    with open(path, "w") as o:
        o.write("%s\n\n%d atoms\n3 atom types\n\n" % (title, len(grains)))
        o.write("0 %.17g xlo xhi\n%.17g %.17g ylo yhi\n%.17g %.17g zlo zhi\n\n" % (w, ylo, yhi, -rmax, rmax))
        o.write("Atoms # sphere\n\n")
        for k, (x, y, r, g) in enumerate(grains):
            x -= math.floor(x / w) * w  # granlab wraps x into [0, W) at its first list build
            if x >= w:
                x -= w
            o.write("%d %d %.17g %.17g %.17g %.17g 0\n" % (k + 1, g + 1, 2.0 * r, hdr["rho"], x, y))
    return rmax
