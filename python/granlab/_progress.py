"""Progress display for Sweep.watch(): a tqdm bar where tqdm is installed
(``tqdm.auto``: a widget in a notebook, a text bar in a terminal), else one
plain line per change, as ``granlab watch`` prints when not on a terminal."""

from __future__ import annotations

import sys
import time


def job_fraction(job) -> float:
    """0..1 as the CLI computes it (client/progress.cc)."""
    if job.status == "done":
        return 1.0
    if job.status in ("queued", "unknown"):
        return 0.0
    if job.status == "running" and job.eta_s >= 0 and job.wall_s > 0:
        return job.wall_s / (job.wall_s + job.eta_s)
    if job.cycles_planned > 0:
        return min(max((max(job.cycle, 1) - 1.0) / job.cycles_planned, 0.0), 1.0)
    return 0.0


def sweep_fraction(counts, jobs) -> float:
    if counts.jobs <= 0:
        return 0.0
    f = counts.done + counts.failed + counts.cancelled
    f += sum(job_fraction(j) for j in jobs if j.status == "running")
    return min(1.0, f / counts.jobs)


def _summary(counts) -> str:
    s = f"{counts.done}/{counts.jobs} done, {counts.running} running, {counts.queued} queued"
    if counts.failed:
        s += f", {counts.failed} failed"
    if counts.cancelled:
        s += f", {counts.cancelled} cancelled"
    return s


class TextProgress:
    """One line per change of the totals and of a job's state or cycle."""

    def __init__(self, sweep_id: int, name: str, file=None):
        self.sweep_id, self.name, self.file = sweep_id, name, file or sys.stdout
        self._last_totals = None
        self._jobs = {}

    def set_name(self, name: str) -> None:
        self.name = name

    def _print(self, line: str) -> None:
        print(time.strftime("%H:%M:%S ") + line, file=self.file, flush=True)

    def update(self, counts, jobs) -> None:
        for j in jobs:
            key = (j.status, j.cycle)
            if self._jobs.get(j.id) == key or (j.id not in self._jobs and j.status == "queued"):
                continue
            self._jobs[j.id] = key
            cyc = f"cycle {j.cycle}/{j.cycles_planned}" if j.cycles_planned > 0 else f"cycle {j.cycle}"
            self._print(f" job {j.id:<5} {j.status:<9} {j.params_label()}  {cyc}  {j.states_done} states")
        totals = tuple(counts)
        if totals != self._last_totals:
            self._last_totals = totals
            pct = int(100 * sweep_fraction(counts, jobs))
            name = f' "{self.name}"' if self.name else ""
            self._print(f"sweep {self.sweep_id}{name}  {pct:3d}%  {_summary(counts)}")

    def close(self, counts) -> None:
        print(f"sweep {self.sweep_id} finished: {counts.done} done, {counts.failed} failed, "
              f"{counts.cancelled} cancelled (of {counts.jobs} jobs)", file=self.file, flush=True)


class TqdmProgress:
    """A tqdm bar over the sweep's jobs (running jobs count by their fraction)."""

    def __init__(self, sweep_id: int, name: str, file=None):
        from tqdm.auto import tqdm

        self.sweep_id, self.name = sweep_id, None
        desc = f"sweep {sweep_id}" + (f" {name}" if name else "")
        self.bar = tqdm(total=1, desc=desc, unit="job", file=file, leave=True,
                        bar_format="{l_bar}{bar}| {n:.1f}/{total} jobs [{elapsed}<{remaining}{postfix}]")

    def set_name(self, name: str) -> None:
        if name != self.name:
            self.name = name
            self.bar.set_description_str(f"sweep {self.sweep_id}" + (f" {name}" if name else ""), refresh=False)

    def update(self, counts, jobs) -> None:
        if self.bar.total != counts.jobs and counts.jobs > 0:
            self.bar.total = counts.jobs
        # Never backwards: a running job's fraction follows its ETA, which may grow.
        self.bar.n = max(self.bar.n, round(sweep_fraction(counts, jobs) * counts.jobs, 3))
        self.bar.set_postfix_str(_summary(counts), refresh=False)
        self.bar.refresh()

    def close(self, counts) -> None:
        self.bar.close()


def make(kind, sweep_id: int, name: str, file=None):
    """``kind``: "auto" (tqdm if installed, else text), "tqdm", "text", or None/False (no display)."""
    if kind in (None, False):
        return None
    if kind == "auto":
        try:
            import tqdm  # noqa: F401
        except ImportError:
            kind = "text"
        else:
            kind = "tqdm"
    if kind == "tqdm":
        return TqdmProgress(sweep_id, name, file)
    if kind == "text":
        return TextProgress(sweep_id, name, file)
    from .errors import UsageError

    raise UsageError(f"progress: {kind!r} is not one of 'auto', 'tqdm', 'text', None")
