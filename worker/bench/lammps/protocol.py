#!/usr/bin/env python3
"""The whole loading experiment in granlab and in LAMMPS, state by state.

granlab-worker runs one scene (granlab's deposit, viscous drag, no contact
damping) and writes every state at full precision (--export-layout,
--export-states). The same packing is read into LAMMPS (pair gran/hertz/history,
the same Hertz-Mindlin law as compare.py / in.granlab), which follows
granlab's sequence of states: for each state, the strain step as a ramp of
--ramp-steps steps of `fix move` (sample affine, pistons rigid, so that the
pair style integrates the springs from the imposed relative velocities),
then exactly the relaxation steps granlab took, at granlab's dt, with the
same background drag (fix langevin at T = 0). The two runs are pipelined (one
core each). Every measurement (sigma_yy, Love-Weber sigma_xx, Z, porosity) is
computed by this script, once, from both codes' states; the Mohr-Coulomb
envelope (mu_M) and K_final per cycle from those states with one fit.

Exit status: 0 every check passes, 1 a check failed, 2 a run or usage error.
Standard library only. See README.md ("The whole protocol") for the design.
"""
import argparse
import atexit
import json
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
TOUCH_TOL = 1e-9  # a pair within this fraction of R_i + R_j of tangency touches (granlab's kTouchTolerance)
SELF_TOL = 1e-9  # this script's measurement of granlab's states vs granlab's own numbers
R_AV = 0.00025  # the scene's r_av (m); granlab's thickness t = 2 R_av is the distribution's, not the sample mean
LAMMPS_MARGIN_RMAX = 10.0  # y box beyond the outermost grains (unloading may open the pistons past the start)


class RunError(Exception):
    pass


def die(msg, code=2):
    print("protocol.py: " + msg, file=sys.stderr)
    sys.exit(code)


def rel(a, b):
    d = max(abs(a), abs(b))
    return abs(a - b) / d if d > 0 else 0.0


# --- one state of either code -------------------------------------------------

class Snap:
    """Particles of one state (index order of the code that wrote it), with
    contacts (i, j, dx, dy, Fx, Fy): branch vector d = x_j - x_i (periodic
    image included) and the contact force on j from i."""

    def __init__(self, width, rho):
        self.width = width
        self.rho = rho
        self.ids, self.group, self.x, self.y, self.r = [], [], [], [], []
        self.vx, self.vy, self.w = [], [], []
        self.contacts = []


def wrap_dx(dx, w):
    return dx - w * round(dx / w)


def disk_area_below(yc, r, y):
    u = max(-1.0, min(1.0, (y - yc) / r))
    return r * r * (u * math.sqrt(1.0 - u * u) + math.asin(u) + 0.5 * math.pi)


def near_pairs(s):
    """Pairs within TOUCH_TOL of touching, from positions only (cell list,
    x periodic), skipping piston-piston pairs: (i, j, xi, sumr)."""
    n = len(s.x)
    rmax = max(s.r)
    w = s.width
    cell = 2.0 * rmax * (1.0 + 1e-6)
    ncx = max(1, int(w // cell))
    cw = w / ncx
    ymin = min(s.y)
    cells = {}
    for i in range(n):
        cx = int((s.x[i] % w) // cw) % ncx
        cy = int((s.y[i] - ymin) // cell)
        cells.setdefault((cx, cy), []).append(i)
    out = []
    for (cx, cy), members in cells.items():
        for ox in (-1, 0, 1) if ncx >= 3 else range(-cx, ncx - cx):
            for oy in (-1, 0, 1):
                other = cells.get(((cx + ox) % ncx, cy + oy))
                if not other:
                    continue
                for i in members:
                    for j in other:
                        if j <= i:
                            continue
                        if s.group[i] and s.group[j]:
                            continue
                        dx = wrap_dx(s.x[j] - s.x[i], w)
                        dy = s.y[j] - s.y[i]
                        sumr = s.r[i] + s.r[j]
                        d2 = dx * dx + dy * dy
                        if d2 > (sumr * (1.0 + 2 * TOUCH_TOL)) ** 2:
                            continue
                        xi = sumr - math.sqrt(d2)
                        if xi > -TOUCH_TOL * sumr:
                            out.append((i, j, xi, sumr))
    # ncx < 3: the offsets above may visit one neighbour cell twice
    return sorted(set(out))


def faces(s):
    fb = max(s.y[i] + s.r[i] for i in range(len(s.x)) if s.group[i] == 1)
    ft = min(s.y[i] - s.r[i] for i in range(len(s.x)) if s.group[i] == 2)
    return fb, ft


def measure(s, h0, t):
    """granlab's definitions (docs/physics.md, "Measurements"): sigma_yy from the
    piston forces / (W t); Love-Weber sigma_xx = -sum over sample grains of
    f (x_c - x_g) / (W h t), contact point at mid-overlap; Z = contacts per
    sample grain (piston contacts included, pistons not grains, xi >
    -1e-9 (R_i + R_j)); porosity of the sample between the faces."""
    w = s.width
    fb, ft = faces(s)
    h = ft - fb
    m = {"h": h, "eps": (h0 - h) / h0 if h0 else 0.0}
    fyb = fyt = 0.0
    lxx = lyy = 0.0
    for i, j, dx, dy, fx, fy in s.contacts:
        gi, gj = s.group[i], s.group[j]
        if gj == 1:
            fyb += fy
        elif gj == 2:
            fyt += fy
        if gi == 1:
            fyb -= fy
        elif gi == 2:
            fyt -= fy
        d = math.hypot(dx, dy)
        nx, ny = dx / d, dy / d
        xi = s.r[i] + s.r[j] - d
        ai = s.r[i] - 0.5 * xi  # x_c - x_i = ai n ; x_c - x_j = ai n - d
        if gi == 0:  # force on i is -F
            lxx += fx * ai * nx
            lyy += fy * ai * ny
        if gj == 0:  # force on j is +F
            lxx -= fx * (ai * nx - dx)
            lyy -= fy * (ai * ny - dy)
    m["sigma_yy_bottom"] = -fyb / (w * t)
    m["sigma_yy_top"] = fyt / (w * t)
    m["sigma_yy"] = 0.5 * (m["sigma_yy_bottom"] + m["sigma_yy_top"])
    m["lw_xx"] = lxx / (w * h * t)
    m["lw_yy"] = lyy / (w * h * t)
    nsample = sum(1 for g in s.group if g == 0)
    count = 0
    for i, j, xi, sumr in near_pairs(s):
        count += (s.group[i] == 0) + (s.group[j] == 0)
    m["Z"] = count / nsample
    solid = 0.0
    for i in range(len(s.x)):
        if s.group[i] == 0:
            solid += disk_area_below(s.y[i], s.r[i], ft) - disk_area_below(s.y[i], s.r[i], fb)
    m["porosity"] = 1.0 - solid / (w * h)
    ke = 0.0
    for i in range(len(s.x)):
        if s.group[i] == 0:
            mass = 4.0 / 3.0 * math.pi * s.r[i] ** 3 * s.rho
            ke += 0.5 * mass * (s.vx[i] ** 2 + s.vy[i] ** 2 + 0.4 * s.r[i] ** 2 * s.w[i] ** 2)
    m["kinetic"] = ke
    return m


# --- granlab ------------------------------------------------------------------

def read_layout(path):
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
    if hdr is None or not grains:
        raise RunError("%s: not a granlab layout" % path)
    for key in ("width", "dt", "kn", "ks", "mu", "rho", "rotation", "t_c", "viscous_eta", "moving", "springs"):
        if key not in hdr:
            raise RunError("%s: header lacks %r (granlab-worker older than --export-layout with t_c?)" % (path, key))
    return hdr, grains


class StatesReader:
    """Reads granlab-worker --export-states blocks as they are written."""

    def __init__(self, path):
        self.path = path
        self.f = None
        self.buf = ""

    def _line(self, deadline):
        while "\n" not in self.buf:
            if self.f is None:
                if os.path.exists(self.path):
                    self.f = open(self.path)
                else:
                    time.sleep(0.01)
                    if time.time() > deadline:
                        raise RunError("no %s from granlab-worker" % self.path)
                    continue
            chunk = self.f.read(1 << 20)
            if not chunk:
                if time.time() > deadline:
                    raise RunError("%s: truncated state block" % self.path)
                time.sleep(0.005)
            self.buf += chunk
        ln, self.buf = self.buf.split("\n", 1)
        return ln

    def next_block(self, params, timeout=60.0):
        deadline = time.time() + timeout
        head = self._line(deadline).split()
        if head[:2] != ["#", "state"]:
            raise RunError("%s: expected a '# state' header, got %r" % (self.path, " ".join(head[:4])))
        kv = dict(zip(head[1::2], head[2::2]))
        info = {"index": int(kv["state"]), "cycle": int(kv["cycle"]), "phase": kv["phase"],
                "dt": float(kv["dt"]), "t_c": float(kv["t_c"]), "sim_time": float(kv["sim_time"]),
                "steps_total": int(kv["steps"]), "retries": int(kv["retries"])}
        s = Snap(params["width"], params["rho"])
        for _ in range(int(kv["particles"])):
            t = self._line(deadline).split()
            s.ids.append(int(t[1]))
            s.group.append(int(t[2]))
            for arr, v in zip((s.x, s.y, s.r, s.vx, s.vy, s.w), t[3:9]):
                arr.append(float(v))
        kn, ks, mu = params["kn"], params["ks"], params["mu"]
        for _ in range(int(kv["pairs"])):
            t = self._line(deadline).split()
            i, j, shift, xs = int(t[1]), int(t[2]), float(t[3]), float(t[4])
            dx = s.x[j] - s.x[i] + shift
            dy = s.y[j] - s.y[i]
            d = math.hypot(dx, dy)
            xi = s.r[i] + s.r[j] - d
            if xi <= 0.0:
                continue
            nx, ny = dx / d, dy / d
            sq = math.sqrt(xi) * math.sqrt(s.r[i] * s.r[j] / (s.r[i] + s.r[j]))
            fn = sq * kn * xi  # gamma_n = 0 in these scenes
            f = sq * ks * xs
            if abs(f) > mu * fn:
                f = math.copysign(mu * fn, f)
            s.contacts.append((i, j, dx, dy, fn * nx + f * ny, fn * ny - f * nx))
        return info, s


def scene_for(case, args, seed):
    sc = {"width_rmax": args.width_rmax, "height_rmax": args.height_rmax, "polydispersity": 0.5, "r_av": R_AV,
            "seed": seed, "mu": case["mu"], "rotation": case["rot"], "damping": "viscous",
            "viscous_coeff": args.viscous_coeff, "gamma_n": 0, "gamma_s": 0,
            "cycles": args.cycles, "relax_max_steps": args.relax_max_steps}
    for kv in args.set:
        k, v = kv.split("=", 1)
        if k in ("gamma_n", "gamma_s", "damping", "loading", "angularity", "r_av", "strain_step"):
            die("--set %s: the LAMMPS side assumes the script's value" % k)
        try:
            sc[k] = json.loads(v)
        except ValueError:
            sc[k] = v
    return sc


# --- LAMMPS -------------------------------------------------------------------

def write_data(path, hdr, grains):
    """atom_style sphere, type = group + 1, density = rho (read_data makes
    rmass = 4/3 pi r^3 rho also in 2d, granlab's sphere mass)."""
    w = hdr["width"]
    rmax = max(g[2] for g in grains)
    ylo = min(g[1] - g[2] for g in grains) - LAMMPS_MARGIN_RMAX * rmax
    yhi = max(g[1] + g[2] for g in grains) + LAMMPS_MARGIN_RMAX * rmax
    with open(path, "w") as o:
        o.write("granlab deposit (protocol.py)\n\n%d atoms\n3 atom types\n\n" % len(grains))
        o.write("0 %.17g xlo xhi\n%.17g %.17g ylo yhi\n%.17g %.17g zlo zhi\n\n" % (w, ylo, yhi, -rmax, rmax))
        o.write("Atoms # sphere\n\n")
        for k, (x, y, r, g) in enumerate(grains):
            x -= math.floor(x / w) * w
            if x >= w:
                x -= w
            o.write("%d %d %.17g %.17g %.17g %.17g 0\n" % (k + 1, g + 1, 2.0 * r, hdr["rho"], x, y))
    return rmax


def lmp_header(data, hdr, rmax, rot, damp):
    skin = hdr.get("skin_rmax", 0.1) * rmax
    f = lambda v: "%.17g" % v
    lines = [
        "# protocol.py: granlab's protocol in LAMMPS (see README.md, 'The whole protocol')",
        "units si", "dimension 2", "boundary p f p", "atom_style sphere", "atom_modify map array",
        "newton on", "comm_modify vel yes",
        "read_data %s" % data,
        "group sample type 1", "group bottom type 2", "group top type 3", "group pistons union bottom top",
        "neighbor %s bin" % f(skin),
        "neigh_modify delay 0 every 1 check yes exclude group pistons pistons",
        # Kn = k_n, Kt = k_s (pressure units, nktv2p = 1 in si), gamma_n = gamma_t = 0, dampflag 0
        "pair_style gran/hertz/history %s %s 0.0 0.0 %s 0" % (f(hdr["kn"]), f(hdr["ks"]), f(hdr["mu"])),
        "pair_coeff * *",
        "fix twod all enforce2d",
    ] + drag_fixes(damp, rot) + [
        "compute pl all pair/local dist fx fy p1 p2",
        "compute pp all property/local patom1 patom2",
        "variable zero equal 0.0",
        "variable m1 equal mass[1]",
        'print "CHECK mass1 $(v_m1:%.17g)"',
        "thermo_style custom step", "thermo 0", "thermo_modify lost error",
    ]
    return lines


# fix langevin's "omega yes" drag on spins is ROT_FACTOR * I omega / damp
# (10/3 in this LAMMPS, "rescale ... for spherical particles"; measured at
# start by langevin_rot_factor), granlab's is I omega / t_drag. With rotation
# two fixes at T = 0 give both: translation 1/a + 1/b = 1/t_drag, spin
# ROT_FACTOR/b = 1/t_drag.
ROT_FACTOR = None


def drag_fixes(damp, rot):
    f = lambda v: "%.17g" % v
    if not rot:
        return ["fix drag sample langevin 0.0 0.0 %s 4928459 omega no" % f(damp)]
    b = ROT_FACTOR * damp
    if ROT_FACTOR == 1.0:
        return ["fix drag sample langevin 0.0 0.0 %s 4928459 omega yes" % f(damp)]
    a = damp / (1.0 - 1.0 / ROT_FACTOR)
    return ["fix drag sample langevin 0.0 0.0 %s 4928459 omega no" % f(a),
            "fix dragw sample langevin 0.0 0.0 %s 8213361 omega yes" % f(b)]


def unfix_drag(rot):
    return ["unfix drag"] + (["unfix dragw"] if rot and ROT_FACTOR != 1.0 else [])


def langevin_rot_factor(lmp, tmp):
    """Spin drag of `fix langevin ... omega yes` relative to the translational
    drag, measured on one free sphere: c = ln(omega_N/omega_0) / ln(v_N/v_0)."""
    script = "\n".join([
        "units si", "dimension 2", "boundary p p p", "atom_style sphere", "atom_modify map array",
        "region box block 0 0.01 0 0.01 -0.001 0.001", "create_box 1 box", "create_atoms 1 single 0.005 0.005 0",
        "set group all diameter 0.001 density 2650", "velocity all set 1.0 0 0 units box",
        "set group all omega 0 0 1.0", "pair_style none", "fix twod all enforce2d",
        "fix d all langevin 0.0 0.0 1e-6 12345 omega yes", "fix i all nve/sphere", "timestep 1e-10",
        "compute po all property/atom omegaz vx", "compute sw all reduce sum c_po[1] c_po[2]",
        "thermo_style custom step c_sw[1] c_sw[2]", "run 1000 post no",
        'print "RATIO $(c_sw[1]:%.17g) $(c_sw[2]:%.17g)"', ""])
    p = subprocess.run([lmp, "-nocite", "-echo", "none", "-log", "none"], input=script, capture_output=True,
                       text=True, cwd=tmp)
    for ln in p.stdout.splitlines():
        if ln.startswith("RATIO "):
            w, v = (float(t) for t in ln.split()[1:3])
            c = math.log(w) / math.log(v)
            for known in (1.0, 10.0 / 3.0):
                if abs(c - known) < 1e-3 * known:
                    return known, c
            raise RunError("fix langevin omega yes: spin drag %.6g x the translational one, neither 1 nor 10/3" % c)
    raise RunError("the fix langevin check failed:\n" + p.stdout[-2000:] + p.stderr[-2000:])


def lmp_state(k, move, segments, rot, nramp, restore, dumpdir, step0, damp_now):
    """Commands for one state: the ramp, the velocity restore, the relaxation
    segments [(steps, dt, damp)], the dumps. Returns (lines, step after, damp)."""
    f = lambda v: "%.17g" % v
    d, yc, dpb, dpt, dtr = move["d"], move["yc"], move["dy_bottom"], move["dy_top"], move["dt"]
    L = ["# state %d: d_eps %s about yc %s, pistons %s %s" % (k, f(d), f(yc), f(dpb), f(dpt)),
         "fix s0 all store/state 0 y vx vy%s" % (" omegaz" if rot else "")]
    disp = "((type==1)*(f_s0[1]-%s)*(%s)+(type==2)*(%s)+(type==3)*(%s))" % (f(yc), f(-d), f(dpb), f(dpt))
    L += ["variable fr equal (step-%d)/%d" % (step0, nramp),
          "variable dya atom v_fr*%s" % disp,
          "variable vya atom %s/%s" % (disp, f(nramp * dtr))]
    if rot:
        L.append("set group sample omega 0 0 0")
    L += ["fix mv all move variable v_zero v_dya NULL v_zero v_vya NULL",
          "timestep %s" % f(dtr),
          "run %d post no" % nramp,
          "unfix mv",
          "velocity pistons set 0 0 0 units box"]
    step = step0 + nramp
    if restore:
        L += ["variable vx0 atom f_s0[2]", "variable vy0 atom f_s0[3]"]
        if rot:
            L += ["variable w0 atom f_s0[4]", "set group sample vx v_vx0 vy v_vy0 omega 0 0 v_w0"]
        else:
            L.append("set group sample vx v_vx0 vy v_vy0")
    else:
        L.append("velocity sample set 0 0 0 units box")
        if rot:
            L.append("set group sample omega 0 0 0")
    L.append("unfix s0")
    L.append("fix integ sample %s" % ("nve/sphere" if rot else "nve"))
    for n, dt, damp in segments:
        if damp != damp_now:
            L += unfix_drag(rot) + drag_fixes(damp, rot)
            damp_now = damp
        L += ["timestep %s" % f(dt), "run %d post no" % n]
        step += n
    L += ["unfix integ",
          "dump da all custom 1 %s/a%d.dump id type x y radius vx vy omegaz fx fy" % (dumpdir, k),
          "dump_modify da format float %.17g",
          "dump dl all local 1 %s/c%d.dump c_pp[1] c_pp[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4] c_pl[5]" % (dumpdir, k),
          "dump_modify dl format float %.17g",
          "run 0 post no", "undump da", "undump dl",
          'print "GLSTATE %d $(step)"' % k]
    return L, step, damp_now


def read_lmp_state(dumpdir, k, width, rho):
    s = Snap(width, rho)
    with open(os.path.join(dumpdir, "a%d.dump" % k)) as f:
        lines = f.read().splitlines()
    start = next(n for n, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    rows = sorted((ln.split() for ln in lines[start:] if ln.strip()), key=lambda t: int(t[0]))
    for t in rows:
        s.ids.append(int(t[0]))
        s.group.append(int(t[1]) - 1)
        s.x.append(float(t[2]))
        s.y.append(float(t[3]))
        s.r.append(float(t[4]))
        s.vx.append(float(t[5]))
        s.vy.append(float(t[6]))
        s.w.append(float(t[7]))
    if [i for i in s.ids] != list(range(1, len(s.ids) + 1)):
        raise RunError("LAMMPS dump a%d: atom ids are not 1..N (lost atoms?)" % k)
    with open(os.path.join(dumpdir, "c%d.dump" % k)) as f:
        lines = f.read().splitlines()
    start = next(n for n, ln in enumerate(lines) if ln.startswith("ITEM: ENTRIES")) + 1
    worst = 0.0
    for ln in lines[start:]:
        t = ln.split()
        if not t:
            continue
        i, j = int(t[0]) - 1, int(t[1]) - 1
        dist, fxn, fyn, fs1, fs2 = (float(v) for v in t[2:7])
        if dist >= s.r[i] + s.r[j]:
            continue
        dx = wrap_dx(s.x[j] - s.x[i], width)
        dy = s.y[j] - s.y[i]
        worst = max(worst, abs(math.hypot(dx, dy) - dist) / dist)
        # pair/local: fx = (x_i - x_j) F_n/r on i, p1 p2 = shear force on i
        s.contacts.append((i, j, dx, dy, -(fxn + fs1), -(fyn + fs2)))
    if worst > 1e-9:
        raise RunError("LAMMPS state %d: pair/local distances differ from the dumped positions by %.1e" % (k, worst))
    return s


# --- one case -------------------------------------------------------------------

def mohr_fit(states):
    """granlab's fit_mohr_coulomb: R = a + b C by least squares over the Mohr
    circles (C = (sigma_yy + sigma_xx)/2, R = |sigma_yy - sigma_xx|/2),
    mu_M = b / sqrt(1 - b^2)."""
    c = [0.5 * (y + x) for y, x in states]
    r = [0.5 * abs(y - x) for y, x in states]
    n = len(c)
    if n < 2:
        return None
    cm, rm = sum(c) / n, sum(r) / n
    sxx = sum((ci - cm) ** 2 for ci in c)
    if sxx <= 0:
        return None
    b = sum((ci - cm) * (ri - rm) for ci, ri in zip(c, r)) / sxx
    if abs(b) >= 1:
        return None
    return b / math.sqrt((1 - b) * (1 + b))


def cycle_analysis(rows, meas):
    """Per cycle: mu_M (Love-Weber sigma_xx) and K_final from the cycle's
    loading states, with the state before them (the previous cycle's last), as
    granlab's Protocol::finish_cycle (states with sigma_yy <= 1e-6 of the peak
    left out)."""
    out = {}
    cycles = sorted(set(r["cycle"] for r in rows))
    for c in cycles:
        idx = [k for k, r in enumerate(rows) if r["cycle"] == c and r["phase"] == "load"]
        if not idx:
            continue
        first = [idx[0] - 1] if idx[0] > 0 and rows[idx[0] - 1]["cycle"] == c - 1 else []
        sel = first + idx
        peak = max(meas[k]["sigma_yy"] for k in sel)
        sel = [k for k in sel if meas[k]["sigma_yy"] > 1e-6 * peak]
        mu = mohr_fit([(meas[k]["sigma_yy"], meas[k]["lw_xx"]) for k in sel])
        kf = None
        if len(sel) >= 2:
            a, b = meas[sel[-2]], meas[sel[-1]]
            de = b["eps"] - a["eps"]
            if de != 0:
                kf = ((b["sigma_yy"] - a["sigma_yy"]) + 2 * (b["lw_xx"] - a["lw_xx"])) / (3 * de)
        complete = any(r["cycle"] == c and r["phase"] == "unload" for r in rows)
        out[c] = {"mu": mu, "k": kf, "states": len(sel), "last": sel[-1], "has_unload": complete}
    return out


def segments_for(prev, cur, steps, coeff, warnings, k):
    """The relaxation of state k as runs of constant dt: granlab's guard may
    have re-sized dt (overlap) or halved it (energy) inside the state; its
    restore-and-retry discards the failed chunk, so the state is n_old steps
    at the old dt and the rest at the new one, found from the simulated time."""
    dt0, dt1 = prev["dt"], cur["dt"]
    dtime = cur["sim_time"] - prev["sim_time"]
    if cur["steps_total"] - prev["steps_total"] != steps:
        raise RunError("state %d: %d steps in the JSON row but %d in the state dump"
                       % (k, steps, cur["steps_total"] - prev["steps_total"]))
    damp0, damp1 = prev["t_c"] / coeff, cur["t_c"] / coeff
    if dt0 == dt1 and prev["t_c"] == cur["t_c"]:
        if abs(dtime - steps * dt1) > 1e-6 * dt1 + 1e-9 * dtime:
            raise RunError("state %d: simulated time %.17g is not %d x dt" % (k, dtime, steps))
        return [(steps, dt1, damp1)]
    n_old = (dtime - steps * dt1) / (dt0 - dt1) if dt0 != dt1 else 0.0
    n = int(round(n_old))
    if not (0 <= n <= steps) or abs(n_old - n) > 1e-3:
        raise RunError("state %d: dt %.6g -> %.6g but the simulated time fits no split (%.4f steps)"
                       % (k, dt0, dt1, n_old))
    if cur["retries"] - prev["retries"] > 1:
        warnings.append("state %d: %d guard retries, only the last dt change is reproduced"
                        % (k, cur["retries"] - prev["retries"]))
    warnings.append("state %d: granlab's guard changed dt %.6g -> %.6g after %d of %d steps (reproduced)"
                    % (k, dt0, dt1, n, steps))
    segs = []
    if n:
        segs.append((n, dt0, damp0))
    if steps - n:
        segs.append((steps - n, dt1, damp1))
    return segs


def run_case(case, args, tmp):
    """Runs granlab (seed args.seed) and LAMMPS pipelined; returns the result dict."""
    name = "mu%g_%s" % (case["mu"], "rot" if case["rot"] else "nonrot")
    d = os.path.join(tmp, name)
    dumps = os.path.join(d, "lammps")
    os.makedirs(dumps, exist_ok=True)
    scene_path = os.path.join(d, "scene.json")
    with open(scene_path, "w") as f:
        json.dump(scene_for(case, args, args.seed), f, indent=1)
    layout_path = os.path.join(d, "deposit.layout")
    states_path = os.path.join(d, "granlab.states")
    for p in (layout_path, states_path):
        if os.path.exists(p):
            os.remove(p)
    cmd = [args.worker, "run", scene_path, "--json", "--no-snapshots", "--export-layout", layout_path,
           "--export-states", states_path]
    if args.max_states:
        cmd += ["--stop-after-states", str(args.max_states)]
    print("$ " + " ".join(cmd), flush=True)
    t0 = time.time()
    gl_err = open(os.path.join(d, "granlab.stderr"), "w")
    gl = subprocess.Popen(["nice", "-n", "5"] + cmd, stdout=subprocess.PIPE, stderr=gl_err, text=True)
    lmp = None
    lmp_log = os.path.join(d, "lammps.log")
    lmp_in = open(os.path.join(d, "in.protocol"), "w")  # the exact commands, for --keep
    reader = StatesReader(states_path)
    rows_out = open(os.path.join(d, "granlab.jsonl"), "w")
    rows, cycles_gl, infos = [], {}, []
    warnings = []
    step = 0
    expected = {}
    hdr = grains = None
    move_state = None
    try:
        for ln in gl.stdout:
            rows_out.write(ln)
            r = json.loads(ln)
            if r["type"] == "cycle":
                cycles_gl[r["cycle"]] = r
                continue
            if r["type"] != "state":
                continue
            k = len(rows)
            if r["index"] != k:
                raise RunError("granlab state index %d, expected %d" % (r["index"], k))
            if hdr is None:
                hdr, grains = read_layout(layout_path)
                if int(hdr["moving"]) or int(hdr["springs"]):
                    raise RunError("the deposit has %d moving grains and %d loaded springs; LAMMPS starts at rest"
                                   % (hdr["moving"], hdr["springs"]))
                params = {"width": hdr["width"], "kn": hdr["kn"], "ks": hdr["ks"], "mu": hdr["mu"], "rho": hdr["rho"]}
            info, snap = reader.next_block(params)
            if info["index"] != k:
                raise RunError("state dump %d, expected %d" % (info["index"], k))
            rows.append(r)
            infos.append(info)
            # this script's measurement of granlab's state, now (the snapshot is not kept)
            if k == 0:
                h0 = faces(snap)[1] - faces(snap)[0]
                t_th = 2.0 * R_AV
                case["h0"], case["t"] = h0, t_th
            mg = measure(snap, case["h0"], case["t"])
            mg["pos"] = [(snap.ids[i], snap.x[i], snap.y[i]) for i in range(len(snap.x)) if snap.group[i] == 0]
            r["_meas"] = mg
            if k == 0:
                id_order = snap.ids  # layout line n <-> LAMMPS id n+1 <-> granlab id
                case["id_order"] = id_order
                data = os.path.join(d, "deposit.data")
                rmax = write_data(data, hdr, grains)
                case["rmax"] = rmax
                damp = info["t_c"] / args.viscous_coeff
                lmp = subprocess.Popen(["nice", "-n", "5", args.lmp, "-nocite", "-echo", "none", "-screen", "none",
                                        "-log", lmp_log],
                                       stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                                       text=True, cwd=d, env=dict(os.environ, OMP_NUM_THREADS="1"))
                send(lmp, lmp_in, lmp_header(data, hdr, rmax, case["rot"], damp), lmp_log)
                fb = max(g[1] + g[2] for g in grains if g[3] == 1)
                ft = min(g[1] - g[2] for g in grains if g[3] == 2)
                move_state = {"fb": fb, "ft": ft, "h0": ft - fb, "damp": damp}
                continue
            # state k: granlab's strain step (System::strain_y) as a LAMMPS ramp
            sign = 1.0 if r["phase"] == "load" else -1.0
            fb, ft = move_state["fb"], move_state["ft"]
            h = ft - fb
            de = sign * args.strain_step * move_state["h0"] / h
            yc = 0.5 * (fb + ft)
            dyb, dyt = -(fb - yc) * de, -(ft - yc) * de
            move_state["fb"], move_state["ft"] = fb + dyb, ft + dyt
            segs = segments_for(infos[k - 1], info, r["steps"], args.viscous_coeff, warnings, k)
            cmds, step, move_state["damp"] = lmp_state(
                k, {"d": de, "yc": yc, "dy_bottom": dyb, "dy_top": dyt, "dt": infos[k - 1]["dt"]}, segs,
                case["rot"], args.ramp_steps, args.ramp_velocity == "restore", dumps, step, move_state["damp"])
            send(lmp, lmp_in, cmds, lmp_log)
            expected[k] = step
        gl.wait()
        gl_wall = time.time() - t0
        if gl.returncode != 0:
            gl_err.flush()
            raise RunError("granlab-worker failed (rc %d):\n%s" % (gl.returncode, tail(gl_err.name)))
        if lmp is None:
            raise RunError("granlab-worker wrote no state")
        send(lmp, lmp_in, ["quit"], lmp_log)
        lmp.stdin.close()
        lmp.wait()
        lmp_wall = time.time() - t0
        if lmp.returncode != 0 or "ERROR" in open(lmp_log).read():
            raise RunError("lmp failed (rc %d):\n%s" % (lmp.returncode, tail(lmp_log)))
    except BaseException:
        for p in (gl, lmp):
            if p is not None and p.poll() is None:
                p.kill()
        raise
    finally:
        lmp_in.close()
        gl_err.close()
        rows_out.close()
    log = open(lmp_log).read()
    mass1 = next(float(ln.split()[2]) for ln in log.splitlines() if ln.startswith("CHECK mass1 "))
    m1 = 4.0 / 3.0 * math.pi * grains[0][2] ** 3 * hdr["rho"]
    if rel(mass1, m1) > 1e-12:
        raise RunError("LAMMPS mass of atom 1 %.17g, granlab's 4/3 pi r^3 rho = %.17g" % (mass1, m1))
    marks = {}
    loop = 0.0
    for ln in log.splitlines():
        if ln.startswith("Loop time of "):
            loop += float(ln.split()[3])
        if ln.startswith("GLSTATE "):
            t = ln.split()
            marks[int(t[1])] = int(t[2])
    # LAMMPS measurements, same code
    lm_meas = [rows[0]["_meas"]]
    for k in range(1, len(rows)):
        if k not in marks:
            raise RunError("LAMMPS did not finish state %d" % k)
        if marks[k] != expected[k]:
            raise RunError("LAMMPS is at step %d after state %d, expected %d" % (marks[k], k, expected[k]))
        s = read_lmp_state(dumps, k, hdr["width"], hdr["rho"])
        m = measure(s, case["h0"], case["t"])
        m["pos"] = [(case["id_order"][i], s.x[i], s.y[i]) for i in range(len(s.x)) if s.group[i] == 0]
        lm_meas.append(m)
        if not args.keep:
            os.remove(os.path.join(dumps, "a%d.dump" % k))
            os.remove(os.path.join(dumps, "c%d.dump" % k))
    return {"name": name, "rows": rows, "gl": [r["_meas"] for r in rows], "lm": lm_meas, "cycles_gl": cycles_gl,
            "gl_wall": gl_wall, "lmp_wall": lmp_wall, "warnings": warnings, "hdr": hdr, "steps": step,
            "gl_compute": sum(r["wall_s"] for r in rows), "lmp_loop": loop,
            "grains": len(grains)}


def send(lmp, log_copy, lines, lmp_log):
    text = "\n".join(lines) + "\n"
    log_copy.write(text)
    try:
        lmp.stdin.write(text)
        lmp.stdin.flush()
    except BrokenPipeError:
        raise RunError("lmp exited early:\n" + tail(lmp_log))


def tail(path, n=3000):
    try:
        with open(path) as f:
            return f.read()[-n:]
    except OSError:
        return "(no %s)" % path


def position_diff(a, b, width, r_av):
    """rms and max distance between the same sample grain in the two states, / R_av."""
    pb = {i: (x, y) for i, x, y in b}
    s2, mx, n = 0.0, 0.0, 0
    for i, x, y in a:
        xb, yb = pb[i]
        dd = math.hypot(wrap_dx(xb - x, width), yb - y) / r_av
        s2 += dd * dd
        mx = max(mx, dd)
        n += 1
    return math.sqrt(s2 / n), mx


def seed_runs(case, args, tmp, seeds):
    """granlab only, other seeds: the seed-to-seed spread of mu_M and K_final
    per cycle, from granlab's own state rows with this script's fit."""
    procs = []
    try:
        for sd in seeds:
            d = os.path.join(tmp, "mu%g_%s_seed%d" % (case["mu"], "rot" if case["rot"] else "nonrot", sd))
            os.makedirs(d, exist_ok=True)
            sp = os.path.join(d, "scene.json")
            with open(sp, "w") as f:
                json.dump(scene_for(case, args, sd), f, indent=1)
            cmd = ["nice", "-n", "5", args.worker, "run", sp, "--json", "--no-snapshots"]
            if args.max_states:
                cmd += ["--stop-after-states", str(args.max_states)]
            out = open(os.path.join(d, "rows.jsonl"), "w")
            procs.append((sd, subprocess.Popen(cmd, stdout=out, stderr=subprocess.DEVNULL), out, d))
            if len([p for p in procs if p[1].poll() is None]) >= 2:
                procs[-2][1].wait()
        res = {}
        for sd, p, out, d in procs:
            p.wait()
            out.close()
            if p.returncode != 0:
                raise RunError("granlab-worker seed %d failed (rc %d)" % (sd, p.returncode))
            rows = [json.loads(ln) for ln in open(os.path.join(d, "rows.jsonl"))]
            st = [r for r in rows if r["type"] == "state"]
            h0 = None
            meas = []
            for r in st:
                meas.append({"sigma_yy": r["sigma_yy_mpa"] * 1e6, "lw_xx": r["sigma_xx_lw_mpa"] * 1e6, "eps": r["eps_yy"]})
            res[sd] = cycle_analysis(st, meas)
    except BaseException:  # SIGTERM or a failed launch: no granlab-worker outlives the script
        for _, p, _, _ in procs:
            if p.poll() is None:
                p.kill()
        raise
    return res


# --- report -------------------------------------------------------------------

def compact(ks):
    """[1, 2, 3, 7] -> '1-3, 7'"""
    out, start, prev = [], None, None
    for k in ks + [None]:
        if start is not None and (k is None or k != prev + 1):
            out.append("%d" % start if start == prev else "%d-%d" % (start, prev))
            start = None
        if k is not None and start is None:
            start = k
        prev = k
    return ", ".join(out)


def fmt(v, f="%.4g"):
    return "-" if v is None else f % v


def report(res, args, seeds_res):
    rows, gl, lm = res["rows"], res["gl"], res["lm"]
    w = res["hdr"]["width"]
    checks = []  # (name, ok, detail, gating)
    # 1. this script's measurement reproduces granlab's own numbers on granlab's states
    worst = {}
    for r, m in zip(rows, gl):
        for key, jk, scale in (("sigma_yy", "sigma_yy_mpa", 1e6), ("lw_xx", "sigma_xx_lw_mpa", 1e6),
                               ("Z", "coordination", 1), ("porosity", "porosity", 1), ("eps", "eps_yy", 1),
                               ("kinetic", "kinetic_j", 1)):
            a, b = m[key], r[jk] * scale
            e = abs(a - b) / max(abs(b), 1e-300) if key not in ("eps",) else abs(a - b)
            if key in ("sigma_yy", "lw_xx"):
                # granlab rounds nothing; near-zero stresses compare against the state's peak scale
                e = abs(a - b) / max(abs(b), 1e-3 * abs(r["sigma_yy_mpa"] * 1e6), 1.0)
            worst[key] = max(worst.get(key, 0.0), e)
    ok = all(v <= SELF_TOL for v in worst.values())
    checks.append(("measurement: this script on granlab's states = granlab's own numbers (%.0e)" % SELF_TOL, ok,
                   ", ".join("%s %.1e" % kv for kv in worst.items()), True))

    print("\n  state-by-state (first loading branch in full, then every %d-th state; rel = |a-b|/max(|a|,|b|);"
          " dpos = rms / max grain position difference / R_av)" % args.every)
    head = ("  %4s %-6s %8s | %10s %10s %8s | %10s %10s %8s | %6s %6s | %7s %7s | %8s %8s"
            % ("st", "phase", "eps_yy", "syy_gl", "syy_lmp", "rel", "sxxLW_gl", "sxxLW_lmp", "rel",
               "Z_gl", "Z_lmp", "por_gl", "por_lmp", "dpos_rms", "dpos_max"))
    print(head)
    first_branch = [k for k, r in enumerate(rows) if r["cycle"] == 1 and r["phase"] == "load" and k > 0]
    branch_max = {"sigma_yy": (0.0, None), "lw_xx": (0.0, None), "Z": (0.0, None), "porosity": (0.0, None)}
    diverged_at = None
    per_state = []
    for k, r in enumerate(rows):
        a, b = gl[k], lm[k]
        dr, dm = position_diff(a["pos"], b["pos"], w, R_AV)
        ry, rx = rel(a["sigma_yy"], b["sigma_yy"]), rel(a["lw_xx"], b["lw_xx"])
        per_state.append((k, r["cycle"], r["phase"], a["eps"], ry, rx, abs(a["Z"] - b["Z"]),
                          abs(a["porosity"] - b["porosity"]), dr, dm))
        if diverged_at is None and dr > args.diverged_rav:
            diverged_at = k
        if k in first_branch:
            for key, v in (("sigma_yy", ry), ("lw_xx", rx), ("Z", abs(a["Z"] - b["Z"])),
                           ("porosity", abs(a["porosity"] - b["porosity"]))):
                if v > branch_max[key][0]:
                    branch_max[key] = (v, k)
        if k in first_branch or k == 0 or k % args.every == 0 or k == len(rows) - 1:
            print("  %4d %-6s %8.5f | %10.4g %10.4g %8.1e | %10.4g %10.4g %8.1e | %6.3f %6.3f | %7.5f %7.5f | %8.1e %8.1e"
                  % (k, r["phase"], a["eps"], a["sigma_yy"] * 1e-6, b["sigma_yy"] * 1e-6, ry, a["lw_xx"] * 1e-6,
                     b["lw_xx"] * 1e-6, rx, a["Z"], b["Z"], a["porosity"], b["porosity"], dr, dm))
    res["per_state"] = per_state
    if args.keep:
        path = os.path.join(args.keep, res["name"], "states.csv")
        with open(path, "w") as o:
            o.write("state,cycle,phase,steps,eps_yy,sigma_yy_gl,sigma_yy_lmp,sigma_xx_lw_gl,sigma_xx_lw_lmp,Z_gl,Z_lmp,"
                    "porosity_gl,porosity_lmp,kinetic_gl,kinetic_lmp,dpos_rms_rav,dpos_max_rav\n")
            for (k, c, ph, e, _, _, _, _, dr, dm), r in zip(per_state, rows):
                a, b = gl[k], lm[k]
                o.write("%d,%d,%s,%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.6g,%.6g\n"
                        % (k, c, ph, r["steps"], e, a["sigma_yy"], b["sigma_yy"], a["lw_xx"], b["lw_xx"], a["Z"], b["Z"],
                           a["porosity"], b["porosity"], a["kinetic"], b["kinetic"], dr, dm))
        print("  (every state of both codes: %s)" % path)
    res["branch_max"] = branch_max
    res["diverged_at"] = diverged_at
    for key, label in (("sigma_yy", "sigma_yy"), ("lw_xx", "sigma_xx (Love-Weber)")):
        v, k = branch_max[key]
        ok = v <= args.tol_state
        checks.append(("first loading branch: %s within %.0f%% at every state" % (label, 100 * args.tol_state), ok,
                       "max rel %.2e at state %s (eps %.5f)" % (v, k, gl[k]["eps"] if k is not None else 0), True))
    for key, label in (("Z", "Z"), ("porosity", "porosity")):
        v, k = branch_max[key]
        checks.append(("first loading branch: %s (reported, not a goal)" % label, True,
                       "max |diff| %.2e at state %s" % (v, k), False))
    # every state (information): stresses above 10 MPa (near sigma_unload the relative error is noise)
    big = [p for p in per_state if gl[p[0]]["sigma_yy"] > 10e6]
    if big:
        wy = max(big, key=lambda p: p[4])
        wx = max(big, key=lambda p: p[5])
        wz = max(per_state, key=lambda p: p[6])
        wp = max(per_state, key=lambda p: p[7])
        wr = max(per_state, key=lambda p: p[8])
        checks.append(("all %d states (sigma_yy > 10 MPa for the stresses)" % len(per_state), True,
                       "max rel sigma_yy %.1e (state %d), sigma_xx %.1e (state %d); max |dZ| %.1e (state %d), "
                       "|d porosity| %.1e (state %d); rms position difference up to %.1e R_av (state %d)%s"
                       % (wy[4], wy[0], wx[5], wx[0], wz[6], wz[0], wp[7], wp[0], wr[8], wr[0],
                          "" if diverged_at is None else "; diverged (> %g R_av rms) at state %d"
                          % (args.diverged_rav, diverged_at)), False))
    unconv = [k for k, r in enumerate(rows) if not r["converged"]]
    if unconv:
        kg = [rows[k]["kinetic_j"] for k in unconv]
        kl = [lm[k]["kinetic"] for k in unconv]
        checks.append(("%d states not static after %d steps in granlab (force ratio >= relax_tol)"
                       % (len(unconv), args.relax_max_steps), True,
                       "states %s; their kinetic energy granlab %.2g..%.2g J, LAMMPS %.2g..%.2g J"
                       % (compact(unconv), min(kg), max(kg), min(kl), max(kl)), False))

    # per cycle
    cyc_gl = cycle_analysis(rows, gl)
    cyc_lm = cycle_analysis(rows, lm)
    res["cyc_gl"], res["cyc_lm"] = cyc_gl, cyc_lm
    fits = [(c, rel(cyc_gl[c]["mu"], r["mu_m_lw"])) for c, r in sorted(res["cycles_gl"].items())
            if c in cyc_gl and r.get("mu_m_lw") is not None and cyc_gl[c]["mu"] is not None]
    if fits:
        checks.append(("fit: this script's Mohr-Coulomb fit of granlab's states = granlab's mu_m_lw (%.0e)" % SELF_TOL,
                       all(e <= SELF_TOL for _, e in fits), ", ".join("cycle %d %.1e" % f for f in fits), True))
    print("\n  per cycle (Love-Weber sigma_xx both sides; granlab's own cycle row for reference: mu_m_lw; its"
          " k_final_mpa uses the line sigma_xx)")
    print("  %5s %6s | %8s %8s %8s %9s | %10s %10s %8s %11s | %9s %12s"
          % ("cycle", "states", "mu_gl", "mu_lmp", "rel", "mu_spread", "K_gl", "K_lmp", "rel", "K_spread",
             "mu_m_lw", "k_final_mpa"))
    for c in sorted(cyc_gl):
        g, l = cyc_gl[c], cyc_lm[c]
        if c not in res["cycles_gl"] and not args.first_loading_only:
            continue  # an unfinished cycle
        spread_mu = spread_k = None
        if seeds_res:
            mus = [seeds_res[s][c]["mu"] for s in seeds_res if c in seeds_res[s] and seeds_res[s][c]["mu"] is not None]
            ks = [seeds_res[s][c]["k"] for s in seeds_res if c in seeds_res[s] and seeds_res[s][c]["k"] is not None]
            if g["mu"] is not None:
                mus.append(g["mu"])
            if g["k"] is not None:
                ks.append(g["k"])
            if len(mus) >= 2:
                spread_mu = max(mus) - min(mus)
            if len(ks) >= 2:
                spread_k = max(ks) - min(ks)
            g["seed_mu"], g["seed_k"] = mus, ks
        g["spread_mu"], g["spread_k"] = spread_mu, spread_k
        cr = res["cycles_gl"].get(c, {})
        rmu = rel(g["mu"], l["mu"]) if g["mu"] is not None and l["mu"] is not None else None
        rk = rel(g["k"], l["k"]) if g["k"] is not None and l["k"] is not None else None
        print("  %5d %6d | %8s %8s %8s %9s | %10s %10s %8s %11s | %9s %12s"
              % (c, g["states"], fmt(g["mu"], "%.4f"), fmt(l["mu"], "%.4f"), fmt(rmu, "%.1e"),
                 fmt(spread_mu, "%.4f"), fmt(g["k"] and g["k"] * 1e-6, "%.1f"), fmt(l["k"] and l["k"] * 1e-6, "%.1f"),
                 fmt(rk, "%.1e"), fmt(spread_k and spread_k * 1e-6, "%.1f"), fmt(cr.get("mu_m_lw"), "%.4f"),
                 fmt(cr.get("k_final_mpa"), "%.1f")))
        # which goal applies: 3% while the two trajectories are still the same one
        diverged = diverged_at is not None and diverged_at <= g["last"]
        for key, label, rr, sp in (("mu", "mu_M", rmu, spread_mu), ("k", "K_final", rk, spread_k)):
            if rr is None:
                checks.append(("cycle %d: %s" % (c, label), False, "no value", True))
                continue
            diff = abs(g[key] - l[key])
            if rr <= args.tol_cycle:
                checks.append(("cycle %d: %s within %.0f%%" % (c, label, 100 * args.tol_cycle), True,
                               "rel %.2e%s" % (rr, " (trajectories diverged at state %d)" % diverged_at
                                               if diverged else ""), True))
            elif diverged and sp is not None:
                checks.append(("cycle %d: %s within the seed spread (trajectories diverged at state %d)"
                               % (c, label, diverged_at), diff <= sp,
                               "|diff| %.4g vs spread (max-min over seeds) %.4g; rel %.2e"
                               % (diff * (1e-6 if key == "k" else 1), sp * (1e-6 if key == "k" else 1), rr), True))
            else:
                checks.append(("cycle %d: %s within %.0f%%%s" % (c, label, 100 * args.tol_cycle,
                                                                 "" if not diverged else " (diverged, no seed spread)"),
                               False, "rel %.2e" % rr, True))
    return checks


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for ln in f:
                if ln.startswith("model name"):
                    return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit():
    try:
        c = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short=12", "HEAD"], capture_output=True,
                           text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return c + (" (working tree modified)" if dirty else "")
    except OSError:
        return "unknown"


def main():
    # SIGTERM (ctest's timeout, kill) unwinds like Ctrl-C: run_case kills granlab-worker and lmp
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(2))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mu", default=None, help="comma list of grain frictions (default 0.3,1.0; CI form 0.3)")
    ap.add_argument("--rotation", default=None, help="comma list of off,on (default off,on; CI form off)")
    ap.add_argument("--cycles", type=int, default=3)
    ap.add_argument("--width-rmax", type=float, default=30.0)
    ap.add_argument("--height-rmax", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--first-loading-only", action="store_true",
                    help="the CI form: one case (mu 0.3, non-rotating unless given), first loading branch only")
    ap.add_argument("--seeds", default=None,
                    help="granlab-only seeds for the seed-to-seed spread of mu_M and K_final (default 2,3; "
                         "none with --first-loading-only)")
    ap.add_argument("--ramp-steps", type=int, default=100, help="LAMMPS steps per strain ramp (fix move)")
    ap.add_argument("--ramp-velocity", choices=("restore", "zero"), default="restore",
                    help="sample velocities after the ramp: those before it (granlab's: a strain step moves "
                         "positions only) or zero")
    ap.add_argument("--viscous-coeff", type=float, default=0.2,
                    help="background drag -(coeff/t_c) m v in both codes (README: 0.05, granlab's default, "
                         "leaves the states moving)")
    ap.add_argument("--relax-max-steps", type=int, default=400000)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another scene key for granlab (JSON value), e.g. dt_safety=0.05; LAMMPS follows "
                         "granlab's dt and steps (not: the damping model, gamma, loading, clumps, r_av, strain_step)")
    ap.add_argument("--tol-state", type=float, default=0.02)
    ap.add_argument("--tol-cycle", type=float, default=0.03)
    ap.add_argument("--diverged-rav", type=float, default=0.01,
                    help="the trajectories count as diverged once the rms distance between the two codes' "
                         "positions of the same grain exceeds this many R_av (then mu_M and K_final may use the "
                         "seed spread instead of --tol-cycle)")
    ap.add_argument("--max-states", type=int, default=0, help="stop after this many states (debugging)")
    ap.add_argument("--every", type=int, default=10, help="table: every N-th state after the first loading branch")
    ap.add_argument("--keep", default=None, help="keep scenes, granlab states, LAMMPS inputs, logs and dumps here")
    ap.add_argument("--skip-without-lammps", action="store_true",
                    help="exit 77 (ctest: skipped) instead of 2 when there is no LAMMPS binary")
    ap.add_argument("--worker", default=os.path.join(ROOT, "build", "bin", "granlab-worker"))
    ap.add_argument("--lmp", default=shutil.which("lmp") or "/usr/bin/lmp")
    a = ap.parse_args()
    a.strain_step = 0.00125  # granlab's default strain_step (the scene leaves it)
    a.eps_max = 0.15
    mus = [float(v) for v in (a.mu or ("0.3" if a.first_loading_only else "0.3,1.0")).split(",")]
    rots = [v.strip() for v in (a.rotation or ("off" if a.first_loading_only else "off,on")).split(",")]
    for v in rots:
        if v not in ("off", "on"):
            die("--rotation: off or on, not %r" % v)
    if a.first_loading_only:
        a.max_states = a.max_states or int(round(a.eps_max / a.strain_step)) + 1
        a.cycles = 1
    seeds = [int(v) for v in (a.seeds if a.seeds is not None else ("" if a.first_loading_only else "2,3")).split(",")
             if v.strip()]
    if not os.path.exists(a.lmp):
        if a.skip_without_lammps:
            print("protocol.py: SKIPPED: no LAMMPS binary at %s (Debian package lammps)" % a.lmp)
            return 77
        die("no LAMMPS binary at %s (Debian package lammps)" % a.lmp)
    if not os.path.exists(a.worker):
        die("no %s: cmake --build build --target granlab-worker" % a.worker)
    tmp = a.keep or tempfile.mkdtemp(prefix="granlab-protocol-")
    os.makedirs(tmp, exist_ok=True)
    if not a.keep:
        atexit.register(shutil.rmtree, tmp, True)

    print("# protocol.py: granlab vs LAMMPS, the whole loading protocol")
    print("# CPU: %s, %d cores; load average %.2f %.2f %.2f" % ((cpu_model(), os.cpu_count()) + os.getloadavg()))
    print("# granlab commit %s; %s" % (git_commit(), subprocess.run([a.lmp, "-h"], capture_output=True, text=True)
                                         .stdout.splitlines()[1].strip()))
    print("# box %g x %g Rmax, delta 0.5, seed %d; damping viscous %g/t_c, gamma_n = gamma_s = 0; %s; LAMMPS ramp %d "
          "steps, velocities %s after it" % (a.width_rmax, a.height_rmax, a.seed, a.viscous_coeff,
                                             "first loading branch" if a.first_loading_only else "%d cycles" % a.cycles,
                                             a.ramp_steps, "restored" if a.ramp_velocity == "restore" else "zeroed"))
    global ROT_FACTOR
    try:
        ROT_FACTOR, c = langevin_rot_factor(a.lmp, tmp)
    except RunError as e:
        die(str(e))
    print("# fix langevin omega yes: spin drag %.4f x the translational (%s)" % (
        c, "one fix" if ROT_FACTOR == 1.0 else "two fixes at T = 0 give granlab's equal drags"))
    t_all = time.time()
    all_checks = []
    results = []
    for mu in mus:
        for rot in rots:
            case = {"mu": mu, "rot": rot == "on"}
            print("\n=== mu %g, rotation %s ===" % (mu, rot), flush=True)
            try:
                res = run_case(case, a, tmp)
                sres = seed_runs(case, a, tmp, seeds) if seeds else None
            except RunError as e:
                die("mu %g rotation %s: %s" % (mu, rot, e))
            print("  %d grains, %d states, %d granlab steps, %d LAMMPS steps (with the ramps); wall %.0f s "
                  "(pipelined; granlab's own state time %.0f s, LAMMPS loop time %.0f s)"
                  % (res["grains"], len(res["rows"]), sum(r["steps"] for r in res["rows"]), res["steps"],
                     res["lmp_wall"], res["gl_compute"], res["lmp_loop"]))
            for wmsg in res["warnings"]:
                print("  note: " + wmsg)
            checks = report(res, a, sres)
            tag = "mu %g rot %s: " % (mu, rot)
            all_checks += [(tag + n, ok, det, g) for n, ok, det, g in checks]
            results.append(res)
    print("\n=== summary (%.0f s) ===" % (time.time() - t_all))
    failed = 0
    for n, ok, det, gating in all_checks:
        verdict = ("PASS" if ok else "FAIL") if gating else "INFO"
        if not ok and gating:
            failed += 1
        print("  %-4s %s: %s" % (verdict, n, det))
    if failed:
        print("\n%d check(s) FAILED" % failed)
        return 1
    print("\nall checks PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
