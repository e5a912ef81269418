"""protocol.py's checks and tables: granlab's states against LAMMPS's, state
by state and per cycle."""
import os
import platform
import subprocess

from measurement import R_AV, cycle_analysis, position_diff, rel

SELF_TOL = 1e-9  # this script's measurement of granlab's states vs granlab's own numbers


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


def self_measurement_check(rows, gl):
    """This script's measurement reproduces granlab's own numbers on granlab's states."""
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
    return ("measurement: this script on granlab's states = granlab's own numbers (%.0e)" % SELF_TOL, ok,
            ", ".join("%s %.1e" % kv for kv in worst.items()), True)


def state_table(res, args):
    """Prints the two codes state by state; (per state, the first loading
    branch's worst differences, the first state where the positions diverged)."""
    rows, gl, lm = res["rows"], res["gl"], res["lm"]
    w = res["hdr"]["width"]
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
    return per_state, branch_max, diverged_at


def write_states_csv(path, per_state, rows, gl, lm):
    """Every state of both codes at full precision (--keep)."""
    with open(path, "w") as o:
        o.write("state,cycle,phase,steps,eps_yy,sigma_yy_gl,sigma_yy_lmp,sigma_xx_lw_gl,sigma_xx_lw_lmp,Z_gl,Z_lmp,"
                "porosity_gl,porosity_lmp,kinetic_gl,kinetic_lmp,dpos_rms_rav,dpos_max_rav\n")
        for (k, c, ph, e, _, _, _, _, dr, dm), r in zip(per_state, rows):
            a, b = gl[k], lm[k]
            o.write("%d,%d,%s,%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.6g,%.6g\n"
                    % (k, c, ph, r["steps"], e, a["sigma_yy"], b["sigma_yy"], a["lw_xx"], b["lw_xx"], a["Z"], b["Z"],
                       a["porosity"], b["porosity"], a["kinetic"], b["kinetic"], dr, dm))
    print("  (every state of both codes: %s)" % path)


def state_checks(res, args, per_state, branch_max, diverged_at):
    """The first loading branch against --tol-state, and what every state says (information)."""
    rows, gl, lm = res["rows"], res["gl"], res["lm"]
    checks = []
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
    return checks


def cycle_checks(res, args, seeds_res, diverged_at):
    """mu_M and K_final per cycle: this script's fit of both codes' states."""
    rows, gl, lm = res["rows"], res["gl"], res["lm"]
    checks = []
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


def report(res, args, seeds_res):
    """Prints the tables; the checks, each (name, ok, detail, gating)."""
    checks = [self_measurement_check(res["rows"], res["gl"])]
    per_state, branch_max, diverged_at = state_table(res, args)
    res["per_state"] = per_state
    if args.keep:
        write_states_csv(os.path.join(args.keep, res["name"], "states.csv"), per_state, res["rows"], res["gl"],
                         res["lm"])
    res["branch_max"] = branch_max
    res["diverged_at"] = diverged_at
    checks += state_checks(res, args, per_state, branch_max, diverged_at)
    checks += cycle_checks(res, args, seeds_res, diverged_at)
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


def git_commit(root):
    try:
        c = subprocess.run(["git", "-C", root, "rev-parse", "--short=12", "HEAD"], capture_output=True,
                           text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return c + (" (working tree modified)" if dirty else "")
    except OSError:
        return "unknown"
