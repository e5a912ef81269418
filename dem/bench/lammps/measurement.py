"""protocol.py's measurement of one state of either code (stresses, Z,
porosity, positions) and the per-cycle fits, the same code for both."""
import math
import os
import time

from layout_file import missing_key, parse_layout

TOUCH_TOL = 1e-9  # a pair within this fraction of R_i + R_j of tangency touches (granlab's kTouchTolerance)
R_AV = 0.00025  # the scene's r_av (m); granlab's thickness t = 2 R_av is the distribution's, not the sample mean


class RunError(Exception):
    pass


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
    hdr, grains = parse_layout(path)
    if hdr is None or not grains:
        raise RunError("%s: not a granlab layout" % path)
    key = missing_key(hdr, ("width", "dt", "kn", "ks", "mu", "rho", "rotation", "t_c", "viscous_eta", "moving",
                            "springs"))
    if key:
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


# --- per cycle ----------------------------------------------------------------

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
