"""The programme's ETA on the recorded timings of a real run (tests/data/timings-w50.csv:
the study's W = 50 disk and polydispersity sweeps, 2 workers; record_timings.py wrote it).
Replayed at 10%, 50% and 90% of the jobs done, the ETA must be within a factor 2 of the
time that was really left; where it names jobs it cannot estimate yet it is a lower
bound and must not exceed twice the real time."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from granlab.programme.eta import Eta, JobTiming, RecordedJob, estimate, replay

DATA = Path(__file__).parent / "data" / "timings-w50.csv"
FACTOR = 2.0


def recorded():
    df = pd.read_csv(DATA)
    return [RecordedJob(kind=(bool(r.rotation), bool(r.clumps), r.width_rmax, len(str(r.cycle_walls_s).split(";"))),
                        start=r.start_s, end=r.end_s,
                        cycle_walls=[float(w) for w in str(r.cycle_walls_s).split(";")])
            for r in df.itertuples()]


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_eta_of_a_recorded_run_is_within_a_factor_two(fraction):
    recs = sorted(recorded(), key=lambda r: r.end)
    assert len(recs) >= 30
    t = recs[max(int(fraction * len(recs)) - 1, 0)].end + 1.0
    eta, real = replay(recs, t)
    assert eta.seconds is not None, eta.text()
    assert eta.seconds <= FACTOR * real, (eta.text(), real)
    if not eta.unknown_jobs:
        assert eta.seconds >= real / FACTOR, (eta.text(), real)
    assert eta.low <= eta.seconds <= eta.high


def test_the_first_cycles_do_not_make_the_eta():
    """The old watch ETA: a job's first states' time per state times the states left (9m33s for a
    sweep that ended 10 s later). Here a running job with no finished cycle and no finished job of
    its kind is not estimated at all, and the text says so."""
    e = estimate([JobTiming(("k",), "running", wall_s=4.0, cycle=1, cycles_planned=3),
                  JobTiming(("k",), "queued", cycles_planned=3)])
    assert e.seconds is None
    assert "estimating" in e.text()


def test_a_finished_kind_prices_the_queue_and_the_tail_is_not_averaged_away():
    done = [JobTiming(("a",), "done", wall_s=100.0) for _ in range(4)]
    queued = [JobTiming(("a",), "queued") for _ in range(3)]
    running = [JobTiming(("a",), "running", wall_s=40.0, cycle=2), JobTiming(("a",), "running", wall_s=90.0, cycle=2)]
    e = estimate(done + running + queued)
    # Two workers: ends at 10 and 60 s; three jobs of 100 s go 10->110, 60->160, 110->210.
    assert e.seconds == pytest.approx(210.0)
    assert isinstance(e, Eta) and "4 finished" in e.basis
