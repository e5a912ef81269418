"""Submitting a programme's sweeps and following them to the end.

Each programme sweep becomes one server sweep named
``programme NAME W<box>: <sweep id>``. A second run finds that sweep (same
name, same axes and base scene) and submits nothing; a changed file submits
a new sweep, and the server reuses every job it already holds (same scene,
same code version), so only new work is queued.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Callable, Dict, List, Optional, TextIO

from ..errors import GranlabError
from . import eta as eta_mod
from .spec import Programme, SweepDef


def sweep_name(p: Programme, s: SweepDef) -> str:
    return f"programme {p.name} W{p.box:g}: {s.id}"


def _same_spec(spec: dict, p: Programme, s: SweepDef) -> bool:
    def close(a, b):
        return len(a) == len(b) and all(abs(float(x) - float(y)) < 1e-12 for x, y in zip(a, b))
    base = dict(p.scene(s))
    cycles = base.pop("cycles", None)
    return (close(spec.get("mu", []), s.mu) and close(spec.get("polydispersity", []), s.delta)
            and close(spec.get("angularity", []), s.angularity)
            and [bool(r) for r in spec.get("rotation", [])] == list(s.rotation)
            and int(spec.get("seeds", 0)) == s.seeds and int(spec.get("first_seed", 1)) == s.first_seed
            and (cycles is None or int(spec.get("cycles", 0)) == int(cycles))
            and spec.get("base_scene", {}) == base)


def find_sweeps(client, p: Programme) -> Dict[str, int]:
    """The server sweeps of this programme at this box that match the file, by programme sweep id."""
    found: Dict[str, int] = {}
    names = {sweep_name(p, s): s for s in p.sweeps}
    for info in client.sweeps():
        s = names.get(info.name)
        if s is None or s.id in found:
            continue
        if _same_spec(info.spec, p, s):
            found[s.id] = info.id
    return found


def submit(client, p: Programme, log: Callable[[str], None] = print) -> Dict[str, int]:
    """Every sweep of the programme on the server (found or submitted), by programme sweep id."""
    ids = find_sweeps(client, p)
    for s in p.sweeps:
        if s.id in ids:
            log(f"sweep {s.id}: server sweep {ids[s.id]} (already submitted, {s.jobs} jobs)")
            continue
        sc = p.scene(s)
        cycles = sc.pop("cycles", None)
        sw = client.submit(mu=s.mu, delta=s.delta, angularity=s.angularity, rotation=s.rotation, cycles=cycles,
                           seeds=s.seeds, first_seed=s.first_seed, scene=sc, name=sweep_name(p, s))
        ids[s.id] = sw.id
        log(f"sweep {s.id}: submitted as server sweep {sw.id}: {sw.submitted_jobs} jobs, "
            f"{sw.known_jobs} already in the store")
    return ids


def _kind(job) -> tuple:
    sc = job.scene
    return (bool(sc.get("rotation")), float(sc.get("angularity", 0)) > 0, sc.get("width_rmax"),
            job.cycles_planned)


def snapshot(client, ids: Dict[str, int]):
    """Every job of the programme once (a job in two sweeps counts once), with its timing."""
    jobs = {}
    for sid in ids.values():
        for j in client.jobs(sid):
            jobs[j.id] = j
    return list(jobs.values())


def timings(jobs) -> List[eta_mod.JobTiming]:
    return [eta_mod.JobTiming(kind=_kind(j), status=j.status, wall_s=float(j.wall_s or 0.0), cycle=int(j.cycle or 0),
                              cycles_planned=int(j.cycles_planned or 0)) for j in jobs]


def progress_line(p: Programme, jobs) -> str:
    n = {k: 0 for k in ("done", "running", "queued", "failed", "cancelled")}
    for j in jobs:
        n[j.status] = n.get(j.status, 0) + 1
    e = eta_mod.estimate(timings(jobs))
    return (f"programme {p.name} W{p.box:g}: {n['done']}/{len(jobs)} jobs done, {n['running']} running, "
            f"{n['queued']} queued, {n['failed']} failed, {n['cancelled']} cancelled; {e.text()}")


def follow(client, p: Programme, ids: Dict[str, int], out: TextIO = sys.stdout, every_s: float = 10.0,
           timeout_s: Optional[float] = None) -> List:
    """Prints a progress line whenever it changes (at most every ``every_s``) until nothing is queued or running."""
    start = time.monotonic()
    last = None
    while True:
        try:
            jobs = snapshot(client, ids)
        except GranlabError as e:
            if getattr(e, "code", None) is None or "UNAVAILABLE" not in str(e.code):
                raise
            print(f"server unreachable ({e.message}); retrying", file=out, flush=True)
            time.sleep(every_s)
            continue
        line = progress_line(p, jobs)
        counts = line.split(";")[0]
        if counts != last:
            print(line, file=out, flush=True)
            last = counts
        if not any(j.status in ("queued", "running") for j in jobs):
            return jobs
        if timeout_s is not None and time.monotonic() - start > timeout_s:
            raise TimeoutError(f"the programme has not finished after {timeout_s:g} s: {line}")
        time.sleep(every_s)


def describe(p: Programme) -> str:
    lines = [f"programme {p.name} ({p.path or 'in memory'}): box {p.box:g} x {p.box * p.aspect:g} Rmax, "
             f"{len(p.sweeps)} sweeps, {p.jobs} jobs (before de-duplication), {len(p.figures)} figures, "
             f"{len(p.claims)} claims"]
    for s in p.sweeps:
        lines.append(f"  {s.id}: {s.jobs} jobs; mu {s.mu}, delta {s.delta}, beta {s.angularity}, rotation "
                     f"{['off', 'on'][0] if s.rotation == [False] else ('on' if s.rotation == [True] else 'both')}, "
                     f"{s.seeds} seed(s) from {s.first_seed}; scene {json.dumps(p.scene(s), sort_keys=True)}")
    return "\n".join(lines)
