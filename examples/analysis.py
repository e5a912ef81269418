#!/usr/bin/env python3
"""Mohr friction against grain friction, from Python: submits a mu sweep (or
reuses one with --sweep ID; resubmitting the same sweep reuses its finished
jobs too), watches it, and plots mu_M(mu) with error bars over the seeds.

    PYTHONPATH=build/python /usr/bin/python3 examples/analysis.py --out mu-m.png
    examples/analysis.py --sweep 7 --out mu-m.png          # an existing sweep

The server and token are found as the CLI finds them (--server, GRANLAB_SERVER,
~/.config/granlab/config.json). Needs python3-matplotlib.
"""

import argparse

import matplotlib

matplotlib.use("Agg")  # files only; no display needed

import granlab  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--server", help="HOST:PORT (default: as the CLI: GRANLAB_SERVER, config file, 127.0.0.1:50551)")
    ap.add_argument("--sweep", type=int, help="plot this sweep instead of submitting one")
    ap.add_argument("--mu", default="0.1:0.6:0.1", help="grain friction values (CLI syntax; default 0.1:0.6:0.1)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cycles", type=int, default=3)
    ap.add_argument("--box", default="20x40", help="width x height in Rmax (default 20x40)")
    ap.add_argument("--out", default="mu-m.png", help="the figure (PNG; .svg etc. by extension)")
    a = ap.parse_args()
    width, height = (float(x) for x in a.box.lower().split("x"))

    client = granlab.connect(server=a.server)
    sweep = client.sweep(a.sweep) if a.sweep else client.submit(
        mu=a.mu, delta=0.5, rotation="on", cycles=a.cycles, seeds=a.seeds,
        scene={"width_rmax": width, "height_rmax": height}, name="analysis.py: mu sweep")
    sweep.watch()
    mohr = sweep.table("mohr")
    for rotation, df in mohr.groupby("rotation"):
        plt.errorbar(df.mu, df.mu_m_mean, yerr=df.mu_m_std, fmt="o-", capsize=3,
                     label=f"rotation {'on' if rotation else 'off'}, {df.jobs_done.min()} seeds")
    scene = sweep.jobs()[0].scene
    plt.xlabel(r"grain friction $\mu$")
    plt.ylabel(r"Mohr friction $\mu_M$ (mean ± std over seeds)")
    plt.title(f"δ = {scene['polydispersity']:g}, {scene['width_rmax']:g} × {scene['height_rmax']:g} Rmax, "
              f"{scene['cycles']} cycles")
    plt.legend()
    plt.savefig(a.out, dpi=110, bbox_inches="tight")
    print(mohr[["mu", "rotation", "mu_m_mean", "mu_m_std", "jobs_done", "jobs_total"]].to_string(index=False))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
