#!/usr/bin/env python3
"""granlab vs LAMMPS on the same jammed packing, one core each.

For each size and case: runs granlab-bench with --export-layout, converts the
layout into a LAMMPS data file, runs /usr/bin/lmp with in.granlab (the same
contact law, dt, steps and frozen pistons) a few times, checks that both codes
see the same contact count and piston forces (within --tol) at the start and
end of the timed run, and prints both throughputs (particle-steps/s) and their
ratio. Exit status 1 if a consistency check fails, 2 on a usage or run error.

Standard library only. See README.md for what is compared and why.
"""
import argparse
import atexit
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

from layout_file import missing_key, parse_layout
from layout_file import write_data as write_layout_data

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))
SKIN_RMAX = 0.1  # granlab Scene::skin_rmax default, for layouts whose header lacks skin_rmax
STYLES = ("hertz", "granular")
STYLE_NAMES = {"hertz": "gran/hertz/history", "granular": "granular hertz+mindlin"}


def die(msg, code=2):
    print("compare.py: " + msg, file=sys.stderr)
    sys.exit(code)


# --- layout -> LAMMPS data ---------------------------------------------------

def read_layout(path):
    hdr, grains = parse_layout(path)
    if hdr is None or not grains:
        die("%s: not a granlab layout (need the '# width W dt DT ...' header and grain lines)" % path)
    key = missing_key(hdr, ("width", "dt", "kn", "ks", "mu", "rho", "rotation"))
    if key:
        die("%s: header lacks %r" % (path, key))
    return hdr, grains


def write_data(path, hdr, grains):
    """The LAMMPS data file (in.granlab checks the mass of atom 1)."""
    return write_layout_data(path, hdr, grains, 4, "granlab layout (compare.py)")


# --- runners ----------------------------------------------------------------

def parse_kv(line):
    return dict(t.split("=", 1) for t in line.split() if "=" in t)


def run_bench(bench, size, case, steps, repeats, layout_path, extra):
    cmd = [bench, "--size", size, "--case", case, "--repeats", str(repeats),
           "--steps-" + size, str(steps), "--export-layout", layout_path] + extra
    print("$ " + " ".join(cmd), flush=True)
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for ln in p.stderr.splitlines():
        if ln.startswith("#"):
            print("  granlab-bench: " + ln, flush=True)
    if p.returncode != 0:
        die("granlab-bench failed (rc %d):\n%s%s" % (p.returncode, p.stdout, p.stderr[-3000:]))
    for ln in p.stdout.splitlines():
        if ln.startswith("case=" + case + " "):
            return parse_kv(ln)
    die("no 'case=%s' line in granlab-bench output:\n%s" % (case, p.stdout))


def lmp_cmd(lmp, infile, data, hdr, skin, style, rot, steps, every):
    v = {"data": data, "dt": "%.17g" % hdr["dt"], "kn": "%.17g" % hdr["kn"], "ks": "%.17g" % hdr["ks"],
         "mu": "%.17g" % hdr["mu"], "skin": "%.17g" % skin, "style": style, "rot": str(rot),
         "steps": str(steps), "every": str(every)}
    cmd = [lmp, "-nocite", "-log", "none", "-echo", "none", "-in", infile]
    for k, val in v.items():
        cmd += ["-var", k, val]
    return cmd


def run_lmp(cmd, workdir):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=workdir, env=env)
    if p.returncode != 0 or "ERROR" in p.stdout:
        die("lmp failed (rc %d): %s\n%s" % (p.returncode, " ".join(cmd), p.stdout[-3000:]))
    out = {"thermo": {}, "warnings": [ln for ln in p.stdout.splitlines() if "WARNING" in ln]}
    in_thermo = False
    for ln in p.stdout.splitlines():
        t = ln.split()
        if ln.startswith("CHECK mass1"):
            out["mass1"] = float(t[2])
        elif t[:1] == ["Step"]:
            in_thermo = True
        elif ln.startswith("Loop time of"):
            in_thermo = False
            m = re.match(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", ln)
            out["loop"], out["procs"], out["steps"], out["atoms"] = (
                float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4)))
        elif ln.startswith("Neighbor list builds"):
            out["builds"] = int(t[-1])
        elif re.match(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s+\|", ln):
            out.setdefault("breakdown", {})[t[0]] = float(ln.split("|")[-1])
        elif in_thermo and len(t) == 4 and t[0].isdigit():
            out["thermo"][int(t[0])] = (float(t[1]), float(t[2]), float(t[3]))
    if "loop" not in out or not out["thermo"]:
        die("could not parse lmp output:\n" + p.stdout[-3000:])
    if out["procs"] != 1:
        die("lmp ran on %d procs, expected 1" % out["procs"])
    return out


def build_replay(tmp):
    """Compiles layout_replay.cc against the project's built core (diagnostics only)."""
    lib = os.path.join(ROOT, "build", "dem", "libgranlab_dem.a")
    common = os.path.join(ROOT, "build", "common", "libgranlab_common.a")
    exe = os.path.join(tmp, "layout_replay")
    if not os.path.exists(lib):
        return None, "no %s (build granlab first)" % lib
    cmd = ["c++", "-std=c++20", "-O3", "-DNDEBUG", "-I", ROOT, "-isystem",
           "/usr/include/eigen3", os.path.join(HERE, "layout_replay.cc"), lib, common, "-lcrypto", "-o", exe]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        return None, "compiling layout_replay failed:\n" + p.stdout[-2000:]
    return exe, None


# The two torque accumulations of the tangential force in dem/forces.h,
# `tq[i] += f * r[i]` (or a register `tqi += f * ri`) and `tq[j] += f * r[j]`.
LEVER_PATTERNS = (re.compile(r"(\btq\w*(?:\[i\])?\s*\+=\s*f\s*\*\s*)(r\[i\]|ri)(\s*;)"),
                  re.compile(r"(\btq\[j\]\s*\+=\s*f\s*\*\s*)(r\[j\])(\s*;)"))


def build_lever_replay(tmp):
    """layout_replay whose force loop applies the tangential torque with pair
    granular's lever arm R - xi/2 instead of R: a copy of dem/forces.h patched
    in tmp shadows the original while system.cc is recompiled (--trace only).
    Shows that this is the only difference between granlab and pair granular
    in the rotating case."""
    src = os.path.join(ROOT, "dem", "forces.h")
    lib = os.path.join(ROOT, "build", "dem", "libgranlab_dem.a")
    common = os.path.join(ROOT, "build", "common", "libgranlab_common.a")
    with open(src) as f:
        text = f.read()
    for pat in LEVER_PATTERNS:
        text, n = pat.subn(r"\1(\2 - 0.5 * xi)\3", text)
        if n != 1:
            return None, "dem/forces.h: %d matches of %s, expected 1" % (n, pat.pattern)
    d = os.path.join(tmp, "lever", "dem")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "forces.h"), "w") as f:
        f.write(text)
    obj = os.path.join(tmp, "system_lever.o")
    exe = os.path.join(tmp, "layout_replay_lever")
    inc = ["-std=c++20", "-O3", "-DNDEBUG", "-I", os.path.join(tmp, "lever"), "-I", ROOT,
           "-isystem", "/usr/include/eigen3"]
    for cmd in ([["c++"] + inc + ["-c", os.path.join(ROOT, "dem", "system.cc"), "-o", obj]],
                [["c++"] + inc + [os.path.join(HERE, "layout_replay.cc"), obj, lib, common, "-lcrypto", "-o", exe]]):
        p = subprocess.run(cmd[0], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if p.returncode != 0:
            return None, "compiling the lever-arm variant failed:\n" + p.stdout[-1500:]
    return exe, None


def run_replay(exe, layout, rot, marks):
    cmd = [exe, layout, "--rotation", str(rot), "--steps", ",".join(str(m) for m in marks)]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        die("layout_replay failed: %s\n%s%s" % (" ".join(cmd), p.stdout, p.stderr))
    res = {"trace": {}}
    for ln in p.stdout.splitlines():
        kv = parse_kv(ln)
        if "dt" in kv:
            res["dt"] = float(kv["dt"])
            res["grains"] = int(kv["grains"])
        elif "step" in kv:
            res["trace"][int(kv["step"])] = (float(kv["contacts"]), float(kv["fy_bottom"]), float(kv["fy_top"]))
        elif "particle_steps_per_s" in kv:
            res["rate"] = float(kv["particle_steps_per_s"])
    return res


# --- comparison -------------------------------------------------------------

def rel(a, b):
    d = max(abs(a), abs(b))
    return abs(a - b) / d if d > 0 else 0.0


QUANTS = (("contacts", 0), ("fy_bottom", 1), ("fy_top", 2))


def check(label, gl, lm, tol, failures, gating=True, tag=""):
    """gl, lm: (contacts, fy_bottom, fy_top). A non-gating check (a LAMMPS
    style whose law is known to differ from granlab's for this case) prints
    DIFF instead of FAIL and does not change the exit status."""
    for name, k in QUANTS:
        r = rel(gl[k], lm[k])
        ok = r <= tol
        verdict = "PASS" if ok else ("FAIL" if gating else "DIFF (known model difference, not gating)")
        fmt = "%.0f" if k == 0 else "%.9g"
        print("    %-18s %-10s granlab=%-18s lammps=%-18s rel=%.2e  %s"
              % (label, name, fmt % gl[k], fmt % lm[k], r, verdict))
        if not ok and gating:
            failures.append("%s%s %s" % (tag, label, name))


def known_difference(style, rot):
    """LAMMPS styles whose contact law is not granlab's for this case."""
    if style == "granular" and rot:
        return ("pair granular applies the tangential force's torque at the contact point, "
                "lever arm R - xi/2 (dist_to_contact in pair_granular.cpp); granlab and "
                "gran/hertz/history use R")
    return None


def trace_marks(steps):
    marks = [m for m in (10, 100, 1000, 10000, 100000) if m < steps]
    return marks + [steps]


def print_trace(gl_trace, lm_trace, ctl_trace, marks, header=True):
    """Relative differences along the run; `ctl` is granlab against itself
    started with x of every sample grain shifted by 1e-15 W (a few ulps), the
    growth of round-off alone in this packing."""
    if header:
        print("    divergence trace: rel. difference granlab vs LAMMPS | control: granlab vs granlab(x + 1e-15 W)")
    cols = "      %8s %10s %10s %10s" % ("step", "contacts", "fy_bottom", "fy_top")
    if ctl_trace:
        cols += " | %10s %10s %10s" % ("contacts", "fy_bottom", "fy_top")
    print(cols)
    for m in [0] + marks:
        if m not in gl_trace or m not in lm_trace:
            continue
        g, l = gl_trace[m], lm_trace[m]
        row = "      %8d %10.2e %10.2e %10.2e" % (m, rel(g[0], l[0]), rel(g[1], l[1]), rel(g[2], l[2]))
        if ctl_trace and m in ctl_trace:
            c = ctl_trace[m]
            row += " | %10.2e %10.2e %10.2e" % (rel(g[0], c[0]), rel(g[1], c[1]), rel(g[2], c[2]))
        print(row)


def perturbed_layout(src, dst, hdr, grains):
    with open(src) as f:
        head = [ln for ln in f.read().splitlines() if ln.startswith("#")]
    with open(dst, "w") as o:
        o.write("\n".join(head) + "\n")
        for x, y, r, g in grains:
            if g == 0:
                x += 1e-15 * hdr["width"]
            o.write("%.17g %.17g %.17g %d\n" % (x, y, r, g))


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", default="large", choices=["large", "small", "both"])
    ap.add_argument("--case", default="nonrot,rot", help="comma list of granlab-bench cases: nonrot, rot")
    ap.add_argument("--steps", type=int, default=None, help="timed steps (default: the bench's, 2000 large / 20000 small)")
    ap.add_argument("--repeats", type=int, default=3, help="granlab-bench timed repeats (median)")
    ap.add_argument("--lmp-repeats", type=int, default=3, help="LAMMPS runs per style (median loop time)")
    ap.add_argument("--styles", default="hertz,granular",
                    help="LAMMPS pair styles: hertz (gran/hertz/history), granular (hertz + mindlin)")
    ap.add_argument("--tol", type=float, default=0.01, help="relative tolerance of the consistency checks")
    ap.add_argument("--strict", action="store_true",
                    help="let every style's checks gate the exit status, also pair granular in the "
                         "rotating case, whose torque lever arm differs from granlab's (README)")
    ap.add_argument("--trace", action="store_true",
                    help="also compare at steps 10, 100, 1000, ... (needs build/dem/libgranlab_dem.a)")
    ap.add_argument("--layout", default=None,
                    help="skip granlab-bench: use this layout file and layout_replay for the granlab side "
                         "(self-test, e.g. with gen_synthetic.py); throughputs are then diagnostic only")
    ap.add_argument("--no-build", action="store_true",
                    help="do not run `ninja -C build granlab-bench` first (the bench binary, the core library "
                         "that layout_replay links and the headers must be from one state of the tree)")
    ap.add_argument("--bench", default=os.path.join(ROOT, "build", "bin", "granlab-bench"))
    ap.add_argument("--lmp", default=shutil.which("lmp") or "/usr/bin/lmp")
    ap.add_argument("--keep", default=None, help="keep layouts, data files and LAMMPS inputs in this directory")
    ap.add_argument("--bench-arg", action="append", default=[], help="extra argument for granlab-bench (repeatable)")
    return ap.parse_args()


def check_setup(a):
    """The cases, styles and sizes to run, checked; granlab-bench built unless --no-build."""
    cases = [c.strip() for c in a.case.split(",") if c.strip()]
    for c in cases:
        if c not in ("nonrot", "rot"):
            die("case %r: only nonrot and rot have a LAMMPS equivalent here" % c)
    styles = [s.strip() for s in a.styles.split(",") if s.strip()]
    for s in styles:
        if s not in STYLES:
            die("style %r: choose from %s" % (s, ", ".join(STYLES)))
    if not os.path.exists(a.lmp):
        die("no LAMMPS binary at %s (Debian package lammps)" % a.lmp)
    if not a.no_build:
        if not os.path.exists(os.path.join(ROOT, "build", "build.ninja")):
            die("no build/build.ninja: cd %s && cmake -S . -B build -G Ninja (or pass --no-build)" % ROOT)
        p = subprocess.run(["ninja", "-C", os.path.join(ROOT, "build"), "granlab-bench"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if p.returncode != 0:
            die("ninja -C build granlab-bench failed (another edit in progress? retry, or --no-build):\n"
                + p.stdout[-3000:])
    if a.layout is None and not os.path.exists(a.bench):
        die("no %s: cd %s && cmake -S . -B build -G Ninja && ninja -C build granlab-bench" % (a.bench, ROOT))
    sizes = ["large", "small"] if a.size == "both" else [a.size]
    if a.layout is not None:
        sizes = ["layout"]
    return cases, styles, sizes


class CaseRun:
    """One size and case: granlab's side once, then each LAMMPS style against it."""

    def __init__(self, a, tmp, infile, replay, size, case, steps):
        self.a, self.tmp, self.infile, self.replay = a, tmp, infile, replay
        self.size, self.case, self.steps = size, case, steps
        self.rot = 1 if case == "rot" else 0
        self.rp = None  # granlab trace, once per case
        self.ctl = None  # control trace (granlab vs perturbed granlab), computed once per case

    def granlab(self):
        """granlab-bench's run (layout_replay's with --layout) and the LAMMPS data file of its layout."""
        a = self.a
        if a.layout is None:
            self.layout = os.path.join(self.tmp, "%s_%s.layout" % (self.size, self.case))
            self.gl = run_bench(a.bench, self.size, self.case, self.steps, a.repeats, self.layout, a.bench_arg)
            self.hdr, self.grains = read_layout(self.layout)
            if int(self.hdr["rotation"]) != self.rot:
                die("%s: header rotation %d but case %s" % (self.layout, int(self.hdr["rotation"]), self.case))
            if rel(float(self.gl["dt"]), self.hdr["dt"]) > 1e-5:
                die("bench dt %s differs from the layout header's %r" % (self.gl["dt"], self.hdr["dt"]))
            if int(self.gl["grains"]) != len(self.grains):
                die("bench grains %s but layout has %d" % (self.gl["grains"], len(self.grains)))
            gl = self.gl
            self.gl_start = (float(gl["contacts_start"]), float(gl["fy_bottom_start"]), float(gl["fy_top_start"]))
            self.gl_end = (float(gl["contacts_end"]), float(gl["fy_bottom_end"]), float(gl["fy_top_end"]))
            self.gl_rate = float(self.gl["particle_steps_per_s"])
            self.gl_note = "granlab-bench median of %d (min %s, max %s)" % (a.repeats, self.gl["min"], self.gl["max"])
        else:
            self.layout = a.layout
            self.hdr, self.grains = read_layout(self.layout)
            rp = run_replay(self.replay, self.layout, self.rot, [self.steps])
            self.hdr = dict(self.hdr, dt=rp["dt"])  # granlab's own dt for this layout and case
            self.gl_start, self.gl_end = rp["trace"][0], rp["trace"][self.steps]
            self.gl_rate = rp["rate"]
            self.gl_note = "layout_replay, one run (diagnostic only)"
        self.data = os.path.join(self.tmp, "%s_%s.data" % (self.size, self.case))
        rmax = write_data(self.data, self.hdr, self.grains)
        self.skin = self.hdr.get("skin_rmax", SKIN_RMAX) * rmax  # the skin granlab ran with (--skin-rmax)
        self.m1_expect = 4.0 / 3.0 * math.pi * self.grains[0][2] ** 3 * self.hdr["rho"]
        print("  %d grains (%d sample, %d bottom, %d top), dt=%.6g s, kn=%g ks=%g mu=%g rho=%g, skin=%.4g m"
              % (len(self.grains), sum(g[3] == 0 for g in self.grains), sum(g[3] == 1 for g in self.grains),
                 sum(g[3] == 2 for g in self.grains), self.hdr["dt"], self.hdr["kn"], self.hdr["ks"], self.hdr["mu"],
                 self.hdr["rho"], self.skin))
        print("  granlab: %.4g particle-steps/s (%s)" % (self.gl_rate, self.gl_note))
        if a.layout is None:
            print("    granlab time breakdown: forces=%s integrate=%s neighbour=%s guards=%s, %s rebuilds"
                  % (self.gl["forces"], self.gl["integrate"], self.gl["neighbour"], self.gl["guards"],
                     self.gl["rebuilds"]))

    def style(self, style, failures, summary, lever_build):
        """LAMMPS with this pair style on the same layout: consistency checks and the throughput ratio."""
        a = self.a
        cmd = lmp_cmd(a.lmp, self.infile, self.data, self.hdr, self.skin, style, self.rot, self.steps, self.steps)
        if a.keep:
            with open(os.path.join(self.tmp, "%s_%s_%s.cmd" % (self.size, self.case, style)), "w") as f:
                f.write(" ".join(cmd) + "\n")
        runs = [run_lmp(cmd, self.tmp) for _ in range(a.lmp_repeats)]
        r0 = runs[0]
        if any(r["thermo"] != r0["thermo"] for r in runs[1:]):
            print("  NOTE: LAMMPS repeats are not bitwise reproducible")
        if rel(r0["mass1"], self.m1_expect) > 1e-12:
            failures.append("%s %s %s mass" % (self.size, self.case, style))
            print("  FAIL mass of atom 1: LAMMPS %.17g vs 4/3 pi r^3 rho = %.17g" % (r0["mass1"], self.m1_expect))
        loops = [r["loop"] for r in runs]
        lm_rate = r0["atoms"] * self.steps / statistics.median(loops)
        print("  LAMMPS %s: %.4g particle-steps/s (median loop time %.4g s of %s; %d atoms x %d steps)"
              % (STYLE_NAMES[style], lm_rate, statistics.median(loops),
                 ", ".join("%.4g" % t for t in loops), r0["atoms"], self.steps))
        bd = r0.get("breakdown", {})
        if bd:
            print("    LAMMPS time breakdown (first run): " + " ".join(
                "%s=%.0f%%" % (k.lower(), v) for k, v in bd.items())
                + ", %s neighbour list builds" % r0.get("builds", "?"))
        for w in sorted(set(r0["warnings"])):
            print("    lmp " + w.strip())
        known = known_difference(style, self.rot)
        gating = a.strict or known is None
        print("  consistency (tolerance %.3g, rel = |a-b|/max(|a|,|b|)%s):"
              % (a.tol, "" if gating else "; NOT GATING: " + known))
        tag = "%s/%s/%s " % (self.size, self.case, style)
        check("start (step 0)", self.gl_start, r0["thermo"][0], a.tol, failures, gating, tag)
        check("end (step %d)" % self.steps, self.gl_end, r0["thermo"][self.steps], a.tol, failures, gating, tag)
        ratio = self.gl_rate / lm_rate
        print("  ratio granlab / LAMMPS %s = %.2f" % (STYLE_NAMES[style], ratio))
        summary.append((self.size, self.case, style, len(self.grains), self.gl_rate, lm_rate, ratio))
        if a.trace and self.replay is not None:
            self.trace(style, lever_build)

    def trace(self, style, lever_build):
        """Both codes at steps 10, 100, 1000, ... against a round-off control."""
        a = self.a
        marks = trace_marks(self.steps)
        if self.rp is None:
            self.rp = run_replay(self.replay, self.layout, self.rot, marks)
        if rel(self.rp["dt"], self.hdr["dt"]) > 1e-15:
            print("    (trace skipped: layout_replay dt %r != %r)" % (self.rp["dt"], self.hdr["dt"]))
            return
        if self.ctl is None:
            pl = os.path.join(self.tmp, "%s_%s_perturbed.layout" % (self.size, self.case))
            perturbed_layout(self.layout, pl, self.hdr, self.grains)
            self.ctl = run_replay(self.replay, pl, self.rot, marks)["trace"]
        every = math.gcd(*([self.steps] + marks))
        lt = run_lmp(lmp_cmd(a.lmp, self.infile, self.data, self.hdr, self.skin, style, self.rot, self.steps, every),
                     self.tmp)
        print_trace(self.rp["trace"], lt["thermo"], self.ctl, marks)
        d_lm = max(rel(x, y) for x, y in zip(self.rp["trace"][self.steps], lt["thermo"][self.steps]))
        d_ctl = max(rel(x, y) for x, y in zip(self.rp["trace"][self.steps], self.ctl[self.steps]))
        print("    at step %d: max rel. difference vs LAMMPS %.1e, round-off control %.1e -> %s"
              % (self.steps, d_lm, d_ctl,
                 "limited by chaotic divergence (the control is as large)" if d_ctl >= 0.1 * d_lm
                 else "round-off level" if d_lm < 1e-6
                 else "a model difference (the control is >10x smaller)"))
        if known_difference(style, self.rot):
            if "build" not in lever_build:
                lever_build["build"] = build_lever_replay(self.tmp)
            lever, err = lever_build["build"]
            if lever is None:
                print("    (lever-arm control skipped: %s)" % err)
            else:
                lv = run_replay(lever, self.layout, self.rot, marks)["trace"]
                print("    lever-arm control: granlab rebuilt with torque lever R - xi/2 "
                      "(pair granular's) vs LAMMPS:")
                print_trace(lv, lt["thermo"], None, marks, header=False)
        if a.layout is None and any(rel(x, y) > 1e-8 for x, y in zip(self.rp["trace"][self.steps], self.gl_end)):
            print("    NOTE: layout_replay's end state differs from granlab-bench's "
                  "(%s vs %s): the trace is not the bench's run" % (self.rp["trace"][self.steps], self.gl_end))


def print_summary(a, summary, failures):
    print("\n# load average at end: %.2f %.2f %.2f" % os.getloadavg())
    print("\n=== summary (particle-steps/s, one core) ===")
    print("%-6s %-7s %-24s %7s %11s %11s %7s" % ("size", "case", "LAMMPS style", "grains", "granlab", "LAMMPS", "ratio"))
    for size, case, style, n, g, l, r in summary:
        print("%-6s %-7s %-24s %7d %11.4g %11.4g %7.2f" % (size, case, STYLE_NAMES[style], n, g, l, r))
    if a.layout is not None:
        print("(granlab numbers from layout_replay: diagnostic, not the benchmark's)")
    if failures:
        print("\nFAILED consistency checks: " + "; ".join(failures))
        return 1
    print("\nall consistency checks PASS")
    return 0


def main():
    a = parse_args()
    cases, styles, sizes = check_setup(a)
    tmp = a.keep or tempfile.mkdtemp(prefix="granlab-lammps-")
    os.makedirs(tmp, exist_ok=True)
    if not a.keep:
        atexit.register(shutil.rmtree, tmp, True)
    infile = os.path.join(HERE, "in.granlab")
    replay = None
    if a.trace or a.layout is not None:
        replay, err = build_replay(tmp)
        if replay is None:
            if a.layout is not None:
                die(err)
            print("# --trace disabled: " + err)
    print("# load average at start: %.2f %.2f %.2f on %d cores (other jobs disturb the timings)"
          % (os.getloadavg() + (os.cpu_count(),)))

    failures = []
    summary = []
    lever_build = {}  # "build": (exe, error) of the lever-arm variant, built on first use
    for size in sizes:
        steps = a.steps if a.steps is not None else (2000 if size in ("large", "layout") else 20000)
        for case in cases:
            print("\n=== size=%s case=%s steps=%d ===" % (size, case, steps), flush=True)
            run = CaseRun(a, tmp, infile, replay, size, case, steps)
            run.granlab()
            for style in styles:
                run.style(style, failures, summary, lever_build)
    return print_summary(a, summary, failures)


if __name__ == "__main__":
    sys.exit(main())
