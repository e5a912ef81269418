"""How long the rest of a programme (or a sweep) will take, and how sure that is.

A job's expected cost comes from what is known, best first:
1. finished jobs of the same kind (same rotation, disks or clumps, box and
   cycles): their median time, and their quartiles for the range;
2. for a running job with a finished cycle and no finished job of its kind:
   its own time per cycle so far, times the cycles left (the first cycle
   holds the deposit and the states below jamming, so this overestimates);
3. nothing: the job is "not yet estimable" and the ETA says so.
A running job's remaining time is its expected cost minus its elapsed time
(never below a tenth of the time per cycle it has shown). The remaining jobs
are then placed on the workers now busy, each to the earliest free one: the
ETA is when the last one ends, so a long job at the tail is not averaged away.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Dict, Iterable, List, Optional, Sequence, Tuple


@dataclass
class JobTiming:
    kind: Tuple                 # jobs of one kind cost about the same
    status: str                 # queued, running, done, failed, cancelled
    wall_s: float = 0.0         # done: its time; running: elapsed so far
    cycle: int = 0              # running: the cycle it is in (1-based)
    cycles_planned: int = 0


@dataclass
class Eta:
    seconds: Optional[float]            # None: nothing to go on yet
    low: Optional[float] = None
    high: Optional[float] = None
    basis: str = ""                     # what it rests on, in words
    unknown_jobs: int = 0               # jobs that could not be estimated (the ETA is then a lower bound)

    def text(self) -> str:
        if self.seconds is None:
            return f"ETA estimating ({self.basis or 'no finished job or cycle yet'})"
        s = f"ETA {fmt_duration(self.seconds)}"
        if self.low is not None and self.high is not None and self.high > self.low:
            s += f" ({fmt_duration(self.low)}-{fmt_duration(self.high)})"
        if self.unknown_jobs:
            s += f", at least: {self.unknown_jobs} job(s) not yet estimable"
        return s + (f"; {self.basis}" if self.basis else "")


def fmt_duration(s: float) -> str:
    s = max(0.0, float(s))
    if s < 60:
        return f"{s:.0f}s"
    if s < 3600:
        return f"{int(s // 60)}m{int(s % 60):02d}s"
    return f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m"


def _quantile(xs: Sequence[float], q: float) -> float:
    v = sorted(xs)
    if not v:
        return math.nan
    pos = q * (len(v) - 1)
    i = int(math.floor(pos))
    j = min(i + 1, len(v) - 1)
    return v[i] + (v[j] - v[i]) * (pos - i)


def _makespan(remaining: Iterable[float], queued: Iterable[float], workers: int) -> float:
    free = sorted(remaining)[:workers]
    free += [0.0] * (workers - len(free))
    extra = sorted(remaining)[workers:]  # more running jobs than workers counted: they queue too
    heapq.heapify(free)
    end = max(free) if free else 0.0
    for c in list(extra) + sorted(queued, reverse=True):
        t = heapq.heappop(free) + c
        end = max(end, t)
        heapq.heappush(free, t)
    return end


def estimate(jobs: Sequence[JobTiming], workers: Optional[int] = None) -> Eta:
    done: Dict[Tuple, List[float]] = {}
    for j in jobs:
        if j.status == "done" and j.wall_s > 0:
            done.setdefault(j.kind, []).append(j.wall_s)
    running = [j for j in jobs if j.status == "running"]
    queued = [j for j in jobs if j.status == "queued"]
    if not running and not queued:
        return Eta(seconds=0.0, low=0.0, high=0.0, basis="nothing left")
    w = workers if workers is not None else len(running)
    if w <= 0:
        return Eta(seconds=None, basis="none of these jobs is running yet: the server is busy with others")

    def cost(j: JobTiming, q: float) -> Optional[float]:
        if j.kind in done:
            return _quantile(done[j.kind], q)
        if j.status == "running" and j.cycle > 1 and j.cycles_planned > 0:
            return j.wall_s / (j.cycle - 1) * j.cycles_planned
        return None

    # A queued job with no finished job of its kind: the running ones of its kind tell.
    own: Dict[Tuple, List[float]] = {}
    for j in running:
        c = cost(j, 0.5)
        if c is not None and j.kind not in done:
            own.setdefault(j.kind, []).append(c)

    out = {}
    unknown = 0
    for label, q in (("mid", 0.5), ("low", 0.25), ("high", 0.75)):
        rem, que, unknown = [], [], 0
        for j in running:
            c = cost(j, q)
            if c is None:
                unknown += 1
                rem.append(0.0)
                continue
            per_cycle = j.wall_s / max(j.cycle - 1, 1)
            rem.append(max(c - j.wall_s, 0.1 * per_cycle))
        for j in queued:
            c = cost(j, q)
            if c is None and j.kind in own:
                c = _quantile(own[j.kind], q)
            if c is None:
                unknown += 1
                continue
            que.append(c)
        out[label] = _makespan(rem, que, w)
    if unknown == len(running) + len(queued):
        return Eta(seconds=None, basis="no finished job or cycle yet", unknown_jobs=unknown)
    kinds = sum(len(v) for v in done.values())
    basis = (f"from {kinds} finished job(s) of {len(done)} kind(s)" if done else "from the running jobs' cycles")
    basis += f", on {w} worker(s)"
    return Eta(seconds=out["mid"], low=min(out.values()), high=max(out.values()), basis=basis, unknown_jobs=unknown)


@dataclass
class RecordedJob:
    """A finished job's timing as a server recorded it: when it started and ended
    (seconds, one clock), its kind, and the worker's time of each cycle."""
    kind: Tuple
    start: float
    end: float
    cycle_walls: Sequence[float]


def replay(records: Sequence[RecordedJob], t: float) -> Tuple[Eta, float]:
    """The ETA this module would have given at time ``t`` of a recorded run, and the real time left."""
    jobs = []
    for r in records:
        if r.end <= t:
            jobs.append(JobTiming(r.kind, "done", wall_s=r.end - r.start, cycles_planned=len(r.cycle_walls)))
        elif r.start <= t:
            elapsed, done_cycles, acc = t - r.start, 0, 0.0
            for w in r.cycle_walls:
                if acc + w > elapsed:
                    break
                acc += w
                done_cycles += 1
            jobs.append(JobTiming(r.kind, "running", wall_s=elapsed, cycle=done_cycles + 1,
                                  cycles_planned=len(r.cycle_walls)))
        else:
            jobs.append(JobTiming(r.kind, "queued", cycles_planned=len(r.cycle_walls)))
    return estimate(jobs), max(r.end for r in records) - t
