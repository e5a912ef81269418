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
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import lammps_run
from lammps_run import langevin_rot_factor, lmp_header, lmp_state, read_lmp_state, segments_for, send, tail, write_data
from measurement import R_AV, RunError, StatesReader, cycle_analysis, faces, measure, read_layout, rel
from protocol_report import cpu_model, git_commit, report

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))


def die(msg, code=2):
    print("protocol.py: " + msg, file=sys.stderr)
    sys.exit(code)


def scene_for(case, args, seed):
    sc = {"width_rmax": args.width_rmax, "height_rmax": args.height_rmax, "polydispersity": 0.5, "r_av": R_AV,
            "seed": seed, "mu": case["mu"], "rotation": case["rot"], "damping": "viscous",
            "viscous_coeff": args.viscous_coeff, "gamma_n": 0, "gamma_s": 0,
            "cycles": args.cycles, "relax_max_steps": args.relax_max_steps,
            # LAMMPS replays granlab's damped dynamics step for step; FIRE
            # (granlab's default) has no counterpart there.
            "relaxation": "damped", "relax_check_every": 200, "relax_tol": 1e-4}
    for kv in args.set:
        k, v = kv.split("=", 1)
        if k in ("gamma_n", "gamma_s", "damping", "loading", "angularity", "r_av", "strain_step", "relaxation"):
            die("--set %s: the LAMMPS side assumes the script's value" % k)
        try:
            sc[k] = json.loads(v)
        except ValueError:
            sc[k] = v
    return sc


# --- one case -------------------------------------------------------------------

def start_granlab(case, args, d):
    """granlab-worker on the case's scene, its state rows on a pipe; (process, its stderr file, layout, states)."""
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
    gl_err = open(os.path.join(d, "granlab.stderr"), "w")
    gl = subprocess.Popen(["nice", "-n", "5"] + cmd, stdout=subprocess.PIPE, stderr=gl_err, text=True)
    return gl, gl_err, layout_path, states_path


def read_deposit(layout_path):
    """The deposit granlab wrote before its first state; LAMMPS starts it at rest."""
    hdr, grains = read_layout(layout_path)
    if int(hdr["moving"]) or int(hdr["springs"]):
        raise RunError("the deposit has %d moving grains and %d loaded springs; LAMMPS starts at rest"
                       % (hdr["moving"], hdr["springs"]))
    return hdr, grains


def start_lammps(case, args, d, hdr, grains, info, lmp_in, lmp_log):
    """lmp on the deposit (state 0); (process, the pistons' state for the strain steps)."""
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
    return lmp, {"fb": fb, "ft": ft, "h0": ft - fb, "damp": damp}


def state_commands(case, args, r, k, infos, move_state, step, warnings, dumps):
    """State k: granlab's strain step (System::strain_y) as a LAMMPS ramp, then
    granlab's relaxation; (the commands, LAMMPS's step after them)."""
    sign = 1.0 if r["phase"] == "load" else -1.0
    fb, ft = move_state["fb"], move_state["ft"]
    h = ft - fb
    de = sign * args.strain_step * move_state["h0"] / h
    yc = 0.5 * (fb + ft)
    dyb, dyt = -(fb - yc) * de, -(ft - yc) * de
    move_state["fb"], move_state["ft"] = fb + dyb, ft + dyt
    segs = segments_for(infos[k - 1], infos[k], r["steps"], args.viscous_coeff, warnings, k)
    cmds, step, move_state["damp"] = lmp_state(
        k, {"d": de, "yc": yc, "dy_bottom": dyb, "dy_top": dyt, "dt": infos[k - 1]["dt"]}, segs,
        case["rot"], args.ramp_steps, args.ramp_velocity == "restore", dumps, step, move_state["damp"])
    return cmds, step


def measure_granlab(case, snap, k):
    """This script's measurement of granlab's state k, now (the snapshot is not kept)."""
    if k == 0:
        h0 = faces(snap)[1] - faces(snap)[0]
        t_th = 2.0 * R_AV
        case["h0"], case["t"] = h0, t_th
    mg = measure(snap, case["h0"], case["t"])
    mg["pos"] = [(snap.ids[i], snap.x[i], snap.y[i]) for i in range(len(snap.x)) if snap.group[i] == 0]
    if k == 0:
        case["id_order"] = snap.ids  # layout line n <-> LAMMPS id n+1 <-> granlab id
    return mg


def finish_runs(gl, gl_err, lmp, lmp_in, lmp_log, t0):
    """Waits for granlab, then tells lmp to quit; (granlab's wall time, LAMMPS's)."""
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
    return gl_wall, lmp_wall


def lammps_log(lmp_log, hdr, grains):
    """The step LAMMPS was at after each state, and its loop time; checks the mass of atom 1."""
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
    return marks, loop


def measure_lammps(case, args, rows, marks, expected, dumps, hdr):
    """LAMMPS's states measured by the same code as granlab's."""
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
    return lm_meas


def run_case(case, args, tmp):
    """Runs granlab (seed args.seed) and LAMMPS pipelined; returns the result dict."""
    name = "mu%g_%s" % (case["mu"], "rot" if case["rot"] else "nonrot")
    d = os.path.join(tmp, name)
    dumps = os.path.join(d, "lammps")
    os.makedirs(dumps, exist_ok=True)
    t0 = time.time()
    gl, gl_err, layout_path, states_path = start_granlab(case, args, d)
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
                hdr, grains = read_deposit(layout_path)
                params = {"width": hdr["width"], "kn": hdr["kn"], "ks": hdr["ks"], "mu": hdr["mu"], "rho": hdr["rho"]}
            info, snap = reader.next_block(params)
            if info["index"] != k:
                raise RunError("state dump %d, expected %d" % (info["index"], k))
            rows.append(r)
            infos.append(info)
            r["_meas"] = measure_granlab(case, snap, k)
            if k == 0:
                lmp, move_state = start_lammps(case, args, d, hdr, grains, info, lmp_in, lmp_log)
                continue
            cmds, step = state_commands(case, args, r, k, infos, move_state, step, warnings, dumps)
            send(lmp, lmp_in, cmds, lmp_log)
            expected[k] = step
        gl_wall, lmp_wall = finish_runs(gl, gl_err, lmp, lmp_in, lmp_log, t0)
    except BaseException:
        for p in (gl, lmp):
            if p is not None and p.poll() is None:
                p.kill()
        raise
    finally:
        lmp_in.close()
        gl_err.close()
        rows_out.close()
    marks, loop = lammps_log(lmp_log, hdr, grains)
    lm_meas = measure_lammps(case, args, rows, marks, expected, dumps, hdr)
    return {"name": name, "rows": rows, "gl": [r["_meas"] for r in rows], "lm": lm_meas, "cycles_gl": cycles_gl,
            "gl_wall": gl_wall, "lmp_wall": lmp_wall, "warnings": warnings, "hdr": hdr, "steps": step,
            "gl_compute": sum(r["wall_s"] for r in rows), "lmp_loop": loop,
            "grains": len(grains)}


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


def parse_args():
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
                    help="background drag -(coeff/t_c) m v in both codes (default 0.2; mu 1.0 without rotation "
                         "needs 1.0: README.md, 'The whole protocol')")
    ap.add_argument("--relax-max-steps", type=int, default=400000)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="another scene key for granlab (JSON value), e.g. dt_safety=0.05; LAMMPS follows "
                         "granlab's dt and steps (not: the damping model, gamma, loading, clumps, r_av, strain_step, relaxation)")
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
    return ap.parse_args()


def print_header(a):
    """The machine, the versions and the run's settings, as comment lines."""
    print("# protocol.py: granlab vs LAMMPS, the whole loading protocol")
    print("# CPU: %s, %d cores; load average %.2f %.2f %.2f" % ((cpu_model(), os.cpu_count()) + os.getloadavg()))
    print("# granlab commit %s; %s" % (git_commit(ROOT), subprocess.run([a.lmp, "-h"], capture_output=True, text=True)
                                         .stdout.splitlines()[1].strip()))
    print("# box %g x %g Rmax, delta 0.5, seed %d; damping viscous %g/t_c, gamma_n = gamma_s = 0; %s; LAMMPS ramp %d "
          "steps, velocities %s after it" % (a.width_rmax, a.height_rmax, a.seed, a.viscous_coeff,
                                             "first loading branch" if a.first_loading_only else "%d cycles" % a.cycles,
                                             a.ramp_steps, "restored" if a.ramp_velocity == "restore" else "zeroed"))


def run_cases(a, mus, rots, seeds, tmp):
    """Every (mu, rotation) case; all their checks, each named for its case."""
    all_checks = []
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
    return all_checks


def summary(all_checks):
    """Prints the verdicts; the exit status."""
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


def main():
    # SIGTERM (ctest's timeout, kill) unwinds like Ctrl-C: run_case kills granlab-worker and lmp
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(2))
    a = parse_args()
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

    print_header(a)
    try:
        lammps_run.ROT_FACTOR, c = langevin_rot_factor(a.lmp, tmp)
    except RunError as e:
        die(str(e))
    print("# fix langevin omega yes: spin drag %.4f x the translational (%s)" % (
        c, "one fix" if lammps_run.ROT_FACTOR == 1.0 else "two fixes at T = 0 give granlab's equal drags"))
    t_all = time.time()
    all_checks = run_cases(a, mus, rots, seeds, tmp)
    print("\n=== summary (%.0f s) ===" % (time.time() - t_all))
    return summary(all_checks)


if __name__ == "__main__":
    sys.exit(main())
