#!/usr/bin/env python3
"""Why mu_M does what it does: the fabric and force anisotropies at the last
loading state of a cycle, against grain friction, with and without rotation,
from standalone `granlab-worker run --json` runs (no server). Prints a
Markdown table: mu_M of the cycle, a_c, a_n, a_t, a_l, the stress-force-
fabric estimate of q/p beside the Love-Weber q/p, the sliding fraction and
Z_m (docs/physics.md, Measurements).

    /usr/bin/python3 examples/anisotropy.py [--worker build/bin/granlab-worker] [--box 30] [--cycles 3]
    PYTHONPATH=build/python /usr/bin/python3 examples/anisotropy.py --store granlab.db --sweep 2

Runs 2 x len(--mu) jobs on --jobs processes; at --box 30 about 15 s on 2 cores.
With --store and --sweep it reads a finished sweep from a server's store
instead (granlab.store, read-only) and averages each (mu, rotation) over its
seeds at the last cycle's final loading state: mean and standard deviation.
"""

import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
import tempfile


def run(worker, box, cycles, seed, mu, rotation, tmp):
    scene = {"width_rmax": box, "height_rmax": 2 * box, "mu": mu, "rotation": rotation, "cycles": cycles,
             "seed": seed}
    path = os.path.join(tmp, f"scene-{mu}-{int(rotation)}.json")
    with open(path, "w") as f:
        json.dump(scene, f)
    out = subprocess.run([worker, "run", "--json", path], capture_output=True, text=True, check=True).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    cycle = next(r for r in rows if r["type"] == "cycle" and r["cycle"] == cycles)
    loading = [r for r in rows if r["type"] == "state" and r["cycle"] == cycles and r["phase"] == "load"]
    return mu, rotation, cycle["mu_m"], max(loading, key=lambda r: r["eps_yy"])


def from_store(path, sweep):
    """Per (mu, rotation): the seeds' last-cycle mu_M and final loading states."""
    import granlab.store

    with granlab.store.open(path) as db:
        states = db.states(sweep=sweep)
        cycles = db.cycles(sweep=sweep)
    out = {}
    for (job, mu, rot), st in states.groupby(["job_id", "mu", "rotation"]):
        last = int(st["cycle"].max())
        cyc = cycles[(cycles["job_id"] == job) & (cycles["cycle"] == last)]
        load = st[(st["cycle"] == last) & (st["phase"] == "load")]
        if cyc.empty or load.empty:
            continue
        row = load.loc[load["eps_yy"].idxmax()].to_dict()
        row["mu_m"] = float(cyc["mu_m"].iloc[0])
        out.setdefault((float(mu), rot is True or str(rot).lower() == "true"), []).append(row)
    return out


def print_store_table(groups) -> None:
    keys = ["mu_m", "a_c", "a_n", "a_t", "a_l", "q_over_p_sff", "q_over_p_lw", "sliding_fraction",
            "mechanical_coordination"]
    print("| μ | rotation | seeds | μ_M | a_c | a_n | a_t | a_l | ½Σ a_k cos 2(θ_k − 90°) | q/p (Love–Weber) | sliding | Z_m |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (mu, rot) in sorted(groups, key=lambda k: (k[1], k[0])):
        rows = groups[(mu, rot)]
        cells = []
        for k in keys:
            v = [r[k] for r in rows if r.get(k) is not None]
            if not v:
                cells.append("–")
                continue
            m = sum(v) / len(v)
            sd = (sum((x - m) ** 2 for x in v) / (len(v) - 1)) ** 0.5 if len(v) > 1 else 0.0
            cells.append(f"{m:.3f} ± {sd:.3f}" if k != "mechanical_coordination" else f"{m:.2f} ± {sd:.2f}")
        print(f"| {mu:g} | {'on' if rot else 'off'} | {len(rows)} | " + " | ".join(cells) + " |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worker", default="build/bin/granlab-worker")
    ap.add_argument("--box", type=float, default=30, help="box width in Rmax (height twice it; default 30)")
    ap.add_argument("--cycles", type=int, default=3, help="the cycle whose last loading state is shown (default 3)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--mu", default="0.1,0.3,0.5,1.0", help="grain friction values, comma-separated")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--store", help="read a sweep from this store (a server's --db) instead of running")
    ap.add_argument("--sweep", type=int, help="with --store: the sweep id")
    a = ap.parse_args()
    if a.store:
        if not a.sweep:
            ap.error("--store needs --sweep ID")
        print_store_table(from_store(a.store, a.sweep))
        return 0
    mus = [float(x) for x in a.mu.split(",")]
    with tempfile.TemporaryDirectory() as tmp, concurrent.futures.ThreadPoolExecutor(a.jobs) as ex:
        res = list(ex.map(lambda p: run(a.worker, a.box, a.cycles, a.seed, *p, tmp),
                          [(mu, rot) for rot in (False, True) for mu in mus]))
    print("| μ | rotation | μ_M | a_c | a_n | a_t | a_l | ½Σ a_k cos 2(θ_k − 90°) | q/p (Love–Weber) | sliding | Z_m |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for mu, rot, mu_m, s in res:
        print(f"| {mu:g} | {'on' if rot else 'off'} | {mu_m:.3f} | {s['a_c']:.3f} | {s['a_n']:.3f} | {s['a_t']:.3f} | "
              f"{s['a_l']:.3f} | {s['q_over_p_sff']:.3f} | {s['q_over_p_lw']:.3f} | {s['sliding_fraction']:.3f} | "
              f"{s['mechanical_coordination']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
