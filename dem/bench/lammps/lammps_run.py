"""The LAMMPS side of protocol.py: the input script for each of granlab's
states, the drag that matches granlab's, and reading LAMMPS's dumps back."""
import math
import os
import subprocess

from layout_file import write_data as write_layout_data
from measurement import RunError, Snap, wrap_dx

LAMMPS_MARGIN_RMAX = 10.0  # y box beyond the outermost grains (unloading may open the pistons past the start)


def write_data(path, hdr, grains):
    return write_layout_data(path, hdr, grains, LAMMPS_MARGIN_RMAX, "granlab deposit (protocol.py)")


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


def segments_for(prev, cur, steps, coeff, warnings, k):
    """The relaxation of state k as runs of constant dt: granlab's guard may
    have re-sized dt (overlap) or halved it (energy) inside the state; its
    restore-and-retry discards the failed chunk, so the state is n_old steps
    at the old dt and the rest at the new one, found from the simulated time."""
    dt0, dt1 = prev["dt"], cur["dt"]
    dtime = cur["sim_time"] - prev["sim_time"]
    # granlab adds dt to its clock once a step: after n steps the clock may be
    # off by up to n half-ulps of its value, which the difference inherits.
    clock_err = steps * 1.2e-16 * max(abs(cur["sim_time"]), abs(prev["sim_time"]))
    if cur["steps_total"] - prev["steps_total"] != steps:
        raise RunError("state %d: %d steps in the JSON row but %d in the state dump"
                       % (k, steps, cur["steps_total"] - prev["steps_total"]))
    damp0, damp1 = prev["t_c"] / coeff, cur["t_c"] / coeff
    if dt0 == dt1 and prev["t_c"] == cur["t_c"]:
        if abs(dtime - steps * dt1) > 1e-6 * dt1 + 1e-9 * dtime + clock_err:
            raise RunError("state %d: simulated time %.17g is not %d x dt" % (k, dtime, steps))
        return [(steps, dt1, damp1)]
    n_old = (dtime - steps * dt1) / (dt0 - dt1) if dt0 != dt1 else 0.0
    n = int(round(n_old))
    if not (0 <= n <= steps) or abs(n_old - n) > 1e-3 + clock_err / abs(dt0 - dt1):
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
