#!/usr/bin/env python3
"""How far one granlab-server scales: N real `granlab-worker serve` processes.

    deploy/bench/scale.py [--bin build/bin] [--workers 1,4,16,64,256] [--window 8] [--samples 3]

For each N: a fresh database, `granlab-server serve --workers 0` on loopback
(lease 30 s, so heartbeats come every 10 s as in production), N real workers
(niced to 19, so the server is not starved by its own workers on this
2-core machine: in production they run on other machines), first idle (no
jobs: they poll Lease with backoff), then on a sweep of N + 4 cheap jobs
(10 x 30 Rmax box, no rotation, 50 cycles: a state every few ms of worker
CPU). Per window it reads the server's utime + stime from /proc/PID/stat and
the stored rows (states + cycles, from the store), and prints the medians
over the windows: rows/s, server CPU % of one core, server CPU ms per stored
row, and per idle worker. Then it extrapolates to the study's scale from the
figures of docs/benchmarks.md (a full job is ~24 core-hours with the
kinetic/elastic relaxation criterion, ~1 core-hour with force_ratio 1e-3,
15 cycles of ~114 states).

Not a timed test: the figures depend on the machine and its load (other
engineers build on it); read them as orders of magnitude and ratios.
"""
import argparse
import os
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time

TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime, stime (fields 14, 15)


def machine_busy():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + v[4]
    return sum(v) - idle, sum(v)


def rows(db):
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        (s,) = con.execute("select coalesce(sum(states_done), 0) from jobs").fetchone()
        (c,) = con.execute("select count(*) from cycles").fetchone()
        (k,) = con.execute("select count(*) from checkpoints").fetchone()
        (run,) = con.execute("select count(*) from jobs where status = 'running'").fetchone()
        return s + c, k, run
    finally:
        con.close()


def window(server_pid, db, seconds):
    c0, (r0, _, _), (b0, t0m), t0 = cpu_s(server_pid), rows(db), machine_busy(), time.monotonic()
    time.sleep(seconds)
    c1, (r1, _, run), (b1, t1m), t1 = cpu_s(server_pid), rows(db), machine_busy(), time.monotonic()
    dt = t1 - t0
    return {"rows_s": (r1 - r0) / dt, "cpu_pct": 100 * (c1 - c0) / dt, "cpu_ms_row": 1e3 * (c1 - c0) / max(1, r1 - r0),  # heartbeats included
            "machine_pct": 100 * (b1 - b0) / max(1, t1m - t0m), "running": run}


def run_n(args, n):
    tmp = tempfile.mkdtemp(prefix=f"granlab-scale-{n}-")
    db, port_file = f"{tmp}/bench.db", f"{tmp}/port"
    srv = subprocess.Popen([f"{args.bin}/granlab-server", "serve", "--listen", "127.0.0.1:0", "--port-file", port_file,
                            "--db", db, "--workers", "0", "--lease-seconds", "30", "--log-level", "warn"],
                           stdout=subprocess.DEVNULL, stderr=open(f"{tmp}/server.log", "w"))
    workers = []
    try:
        for _ in range(200):
            if os.path.exists(port_file):
                break
            time.sleep(0.05)
        addr = "127.0.0.1:" + open(port_file).read().strip()
        wlog = open(f"{tmp}/workers.log", "w")
        for _ in range(n):
            workers.append(subprocess.Popen(["nice", "-n", "19", f"{args.bin}/granlab-worker", "serve", "--server", addr,
                                             "--quiet"], stdout=subprocess.DEVNULL, stderr=wlog))
        time.sleep(6)  # every worker connected and in its poll backoff
        idle = window(srv.pid, db, args.window)
        subprocess.run([f"{args.bin}/granlab", "submit", "--server", addr, "--quiet", "--mu", "0.3", "--delta", "0.5",
                        "--angularity", "0", "--rotation", "off", "--cycles", "50", "--seeds", str(n + 4),
                        "--set", "width_rmax=10", "--set", "height_rmax=30"], check=True, stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while rows(db)[2] < n and time.monotonic() < deadline:  # every worker has a job
            time.sleep(0.5)
        time.sleep(args.warmup)
        ws = [window(srv.pid, db, args.window) for _ in range(args.samples)]
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        (ck_bytes,) = con.execute("select coalesce(avg(length(data)), 0) from checkpoints").fetchone()
        con.close()
        med = {k: statistics.median(w[k] for w in ws) for k in ws[0]}
        med["idle_cpu_pct"] = idle["cpu_pct"]
        med["ck_bytes"] = ck_bytes
        return med
    finally:
        for w in workers:
            w.send_signal(signal.SIGTERM)
        end = time.monotonic() + 60
        for w in workers:
            try:
                w.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                w.kill()
                w.wait()
        srv.send_signal(signal.SIGTERM)
        try:
            srv.wait(timeout=30)
        except subprocess.TimeoutExpired:
            srv.kill()
        subprocess.run(["rm", "-rf", tmp])


def checkpoint_store_ms(tmpdir, mb, repeats=15):
    """Wall ms to commit one checkpoint-sized blob (WAL, synchronous=FULL, as the server's store)."""
    db = f"{tmpdir}/ck.db"
    con = sqlite3.connect(db)
    con.execute("pragma journal_mode=wal")
    con.execute("pragma synchronous=full")
    con.execute("create table checkpoints (job_id integer primary key, data blob)")
    blob = os.urandom(int(mb * 1e6))
    ts = []
    for i in range(repeats):
        t = time.perf_counter()
        con.execute("insert or replace into checkpoints values (?, ?)", (i % 4, blob))
        con.commit()
        ts.append(1e3 * (time.perf_counter() - t))
    con.close()
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default="build/bin")
    ap.add_argument("--workers", default="1,4,16,64,256")
    ap.add_argument("--window", type=float, default=8.0, help="seconds per measurement window")
    ap.add_argument("--samples", type=int, default=3, help="windows per worker count (medians are printed)")
    ap.add_argument("--warmup", type=float, default=4.0)
    ap.add_argument("--writer-rows-s", type=float, default=974,
                    help="the store's write capacity in reports/s (granlab-service-bench --clients 0 --workers 16; "
                         "docs/benchmarks.md)")
    ap.add_argument("--checkpoint-mb", type=float, default=2.0,
                    help="size of a full-size checkpoint (examples/full.json at state 0: 2.0 MB)")
    args = ap.parse_args()
    counts = [int(x) for x in args.workers.split(",")]
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S')}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          f"at start; medians of {args.samples} x {args.window:.0f} s windows")
    print("| workers | jobs running | rows stored/s | heartbeats/s | server CPU (% of a core) | server CPU per row | "
          "idle workers: server CPU | machine busy |")
    print("|---|---|---|---|---|---|---|---|")
    res = {}
    for n in counts:
        m = run_n(args, n)
        res[n] = m
        print(f"| {n} | {m['running']:.0f} | {m['rows_s']:.0f} | {n / 10:.1f} | {m['cpu_pct']:.1f}% | {m['cpu_ms_row']:.2f} ms | "
              f"{m['idle_cpu_pct']:.2f}% ({10 * m['idle_cpu_pct'] / n:.3f} ms/s per worker) | {m['machine_pct']:.0f}% |",
              flush=True)

    # Extrapolation. A full-size job (docs/benchmarks.md): ~24 core-hours at
    # the kinetic/elastic criterion, ~1 core-hour with force_ratio 1e-3; 15
    # cycles of ~114 states (small.json: 228 states in 2 cycles; the number of
    # states per cycle is set by strain_step and eps_max, not by the box size).
    rows_per_job = 15 * 114 + 15
    hb_per_s = 1 / 10.0  # lease 30 s: a heartbeat every 10 s
    busiest = max(res, key=lambda n: res[n]["rows_s"])
    c_row = statistics.median(res[n]["cpu_ms_row"] for n in res) / 1e3
    print(f"\nServer CPU per stored row (median over worker counts): {1e3 * c_row:.2f} ms; "
          f"peak {res[busiest]['rows_s']:.0f} rows/s at {busiest} workers (bounded here by the workers' own CPU).")
    print("A heartbeat is one write transaction like a row; it is counted as one row (conservative).")
    with tempfile.TemporaryDirectory() as td:
        ck_ms = checkpoint_store_ms(td, args.checkpoint_mb)
    print(f"Storing one {args.checkpoint_mb:.1f} MB checkpoint (WAL, synchronous=FULL, this disk): {ck_ms:.1f} ms of the "
          f"writer; a worker uploads one every 300 s (and after each cycle).")
    print(f"Write capacity of the store: {args.writer_rows_s:.0f} reports/s (--writer-rows-s).")
    for label, core_h in (("default criterion, ~24 core-h/job", 24.0), ("force_ratio 1e-3, ~1 core-h/job", 1.0)):
        rows_s = rows_per_job / (core_h * 3600)
        per_worker = rows_s + hb_per_s
        n_cpu = 1 / (per_worker * c_row)
        writer_s = per_worker / args.writer_rows_s + (1 / 300.0) * ck_ms / 1e3  # writer seconds per second
        n_writer = 1 / writer_s
        print(f"- {label}: a worker sends a state every {1 / rows_s:.0f} s ({rows_s:.3f} rows/s) + {hb_per_s:.2f} "
              f"heartbeats/s. Server CPU: one core feeds ~{n_cpu:,.0f} workers; the single writer "
              f"(rows, heartbeats, checkpoints): ~{n_writer:,.0f} workers -> one server feeds ~{min(n_cpu, n_writer):,.0f}")

if __name__ == "__main__":
    main()
