"""The granlab client: the CLI's verbs over gRPC, results as pandas DataFrames.

    import granlab
    client = granlab.connect()                  # server and token as the CLI finds them
    sweep = client.submit(mu="0.1:0.5:0.1", delta=0.5, rotation="off", cycles=3, seeds=3,
                          scene={"width_rmax": 20, "height_rmax": 40}, name="mu pilot")
    sweep.watch()                               # progress bar until it ends
    df = sweep.table("mohr")                    # one row per (mu, delta, beta, rotation)
"""

from __future__ import annotations

import json
import math
import numbers
import time
import warnings
from typing import Dict, List, NamedTuple, Optional

import grpc
import pandas as pd

from . import _progress, _tables, _values
from ._closeable import Closeable
from ._stubs import pb, pb_grpc
from .config import Connection, is_loopback, resolve_connection
from .errors import GranlabError, UsageError, from_rpc_error
from .records import Histograms, Snapshot, parse_row, pick_snapshot

__all__ = ["connect", "Client", "Sweep", "Job", "SweepCounts", "SweepList", "JobList"]

STATUS_NAMES = {pb.JOB_STATUS_UNSPECIFIED: "unknown", pb.QUEUED: "queued", pb.RUNNING: "running",
                pb.DONE: "done", pb.FAILED: "failed", pb.CANCELLED: "cancelled"}
_STATUS_ENUM = {v: k for k, v in STATUS_NAMES.items() if v != "unknown"}
TABLES = ("mohr", "bulk", "cycles", "states")
_TABLE_TIMEOUT_S = 300.0  # as the CLI: table calls get at least 300 s
_TRANSIENT = frozenset({grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED,
                        grpc.StatusCode.INTERNAL, grpc.StatusCode.UNKNOWN, grpc.StatusCode.ABORTED,
                        grpc.StatusCode.CANCELLED, grpc.StatusCode.RESOURCE_EXHAUSTED})


def connect(server: Optional[str] = None, token: Optional[str] = None, tls: Optional[bool] = None,
            ca_cert: Optional[str] = None, *, timeout: float = 30.0, insecure: bool = False) -> "Client":
    """A client for the granlab server found as the CLI finds it (``granlab.config``):
    the arguments, then ``GRANLAB_SERVER`` / ``GRANLAB_TOKEN``, then
    ``~/.config/granlab/config.json`` (``server``, ``token``, ``ca_cert``, ``tls``),
    then ``127.0.0.1:50551`` without a token. ``timeout``: seconds per unary call
    (table calls get at least 300 s). ``insecure``: allow a token in clear text to a
    server off this machine (refused otherwise). Nothing is sent until the first call."""
    return Client(resolve_connection(server=server, token=token, tls=tls, ca_cert=ca_cert, timeout=timeout,
                                     insecure=insecure))


def _id_of(x, what: str) -> int:
    if isinstance(x, (Sweep, Job)):
        return x.id
    if isinstance(x, bool) or not isinstance(x, numbers.Integral) or int(x) < 1:
        raise UsageError(f"{what}: {x!r} is not an ID (a positive integer)")
    return int(x)


def _json_default(v):
    if hasattr(v, "item"):  # numpy scalars
        return v.item()
    if hasattr(v, "tolist"):
        return v.tolist()
    raise TypeError(f"{type(v).__name__} is not JSON serialisable")


class SweepCounts(NamedTuple):
    """A sweep's job totals."""

    jobs: int
    queued: int
    running: int
    done: int
    failed: int
    cancelled: int

    @property
    def finished(self) -> bool:
        """No job is queued or running (as ``granlab watch`` decides)."""
        return self.jobs > 0 and self.queued == 0 and self.running == 0

    @classmethod
    def of(cls, s) -> "SweepCounts":
        return cls(s.jobs, s.queued, s.running, s.done, s.failed, s.cancelled)


class Client(Closeable):
    """A connection to one granlab server. Use ``granlab.connect()``."""

    def __init__(self, connection: Connection):
        self.connection = connection
        options = [("grpc.max_receive_message_length", -1)]  # tables can be large
        if connection.tls:
            roots = None
            if connection.ca_cert_path:
                try:
                    with open(connection.ca_cert_path, "rb") as f:
                        roots = f.read()
                except OSError as e:
                    raise UsageError(f"ca_cert: cannot read '{connection.ca_cert_path}': {e.strerror}") from None
            self._channel = grpc.secure_channel(connection.server, grpc.ssl_channel_credentials(roots), options)
        else:
            if connection.token and not is_loopback(connection.server):
                warnings.warn(f"granlab: insecure=True: the token is sent to {connection.server} without TLS",
                              stacklevel=3)
            self._channel = grpc.insecure_channel(connection.server, options)
        self._stub = pb_grpc.GranlabStub(self._channel)
        self._metadata = (("authorization", "Bearer " + connection.token),) if connection.token else ()

    def __repr__(self) -> str:
        return f"<granlab.Client {self.connection.server}{' tls' if self.connection.tls else ''}>"

    def close(self) -> None:
        self._channel.close()


    # ------------------------------------------------------------------ calls

    def _error(self, e: grpc.RpcError) -> GranlabError:
        return from_rpc_error(e, self.connection.server, self.connection.tls)

    def _call(self, method: str, request, timeout: Optional[float] = None):
        try:
            return getattr(self._stub, method)(request, timeout=timeout or self.connection.timeout_s,
                                               metadata=self._metadata)
        except grpc.RpcError as e:
            raise self._error(e) from None

    def _pages(self, method: str, request, timeout: Optional[float] = None):
        """The pages of a listing, following next_page_token to the end."""
        while True:
            page = self._call(method, request, timeout=timeout)
            yield page
            if not page.next_page_token:
                return
            request.page_token = page.next_page_token

    def _table(self, kind: str, sweep_id: int = 0, job_id: int = 0) -> pd.DataFrame:
        if kind not in TABLES:
            raise UsageError(f"table: {kind!r} is not one of {', '.join(TABLES)}")
        columns, rows = [], []
        for t in self._pages("GetTable", pb.GetTableRequest(table=kind, sweep_id=sweep_id, job_id=job_id),
                             timeout=max(self.connection.timeout_s, _TABLE_TIMEOUT_S)):
            columns = columns or list(t.columns)
            rows.extend(list(r.cells) for r in t.rows)
        return _tables.frame(columns, rows)

    def _rows(self, job_id: int, kind: str, index: int = -1):
        return [r for page in self._pages("GetRows", pb.GetRowsRequest(job_id=job_id, kind=kind, index=index),
                                          timeout=max(self.connection.timeout_s, _TABLE_TIMEOUT_S))
                for r in page.rows]

    # ------------------------------------------------------------------ verbs

    def submit(self, mu=None, delta=None, angularity=None, rotation=None, cycles=None, seeds=None,
               scene: Optional[dict] = None, name: str = "", *, first_seed=None, polydispersity=None) -> "Sweep":
        """Submits a sweep: the product of the axes times ``seeds`` seeds, as ``granlab submit``.

        ``mu``, ``delta`` (polydispersity), ``angularity``: a number, a sequence,
        or the CLI's syntax (``"0.1:1.0:0.1"``, ``"0.1,0.3"``); ``None`` takes the
        base scene's value. ``rotation``: True/False, "on", "off", "both".
        ``cycles``: a count or "until_stationary" (default: ``scene["cycles"]``,
        else the scene default). ``seeds``: 1..1000 (default 1), from
        ``first_seed`` (default 1). ``scene``: base scene keys (``granlab fields``).
        The server checks every value and every job's scene; a bad one raises
        ``RefusedError`` whose message names the field (``spec.mu[1] = ...``).
        Jobs the server already has (same scene and code version) are reused.
        """
        if polydispersity is not None:
            if delta is not None:
                raise UsageError("give delta or polydispersity, not both (they are the same axis)")
            delta = polydispersity
        spec = pb.SweepSpec(name=str(name or ""))
        spec.mu.extend(_values.axis("mu", mu))
        spec.polydispersity.extend(_values.axis("delta", delta))
        spec.angularity.extend(_values.axis("angularity", angularity))
        spec.rotation.extend(_values.rotation(rotation))
        for arg, v in (("seeds", seeds), ("first_seed", first_seed)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, numbers.Integral) or int(v) < 1):
                raise UsageError(f"{arg}: {v!r} is not a positive integer")
        spec.seeds = 1 if seeds is None else int(seeds)
        spec.first_seed = 1 if first_seed is None else int(first_seed)
        base = {}
        if scene is not None:
            if not isinstance(scene, dict):
                raise UsageError(f"scene: must be a dict of scene keys, got {type(scene).__name__}")
            base = dict(scene)
        # As the CLI: the cycle setting travels in the spec, not in the base scene.
        c = _values.cycles(cycles)
        if "cycles" in base:
            from_scene = base.pop("cycles")
            if c is None:
                c = _values.cycles(from_scene)
        if c is not None:
            spec.cycles, spec.until_stationary = c
        if base:
            try:
                spec.base_scene_json = json.dumps(base, allow_nan=False, default=_json_default)
            except (TypeError, ValueError) as e:
                raise UsageError(f"scene: not valid as JSON: {e}") from None
        resp = self._call("SubmitSweep", pb.SubmitSweepRequest(spec=spec))
        return Sweep(self, resp.sweep_id, submitted=resp.jobs, known=resp.known)

    def sweep(self, sweep_id) -> "Sweep":
        """One sweep by its id (raises ``RefusedError`` if there is none, ``AuthError`` if not yours)."""
        s = Sweep(self, _id_of(sweep_id, "sweep"))
        return s.refresh()

    def job(self, job_id) -> "Job":
        """One job by its id."""
        return Job(self, self._call("GetJob", pb.GetJobRequest(job_id=_id_of(job_id, "job"))))

    def sweeps(self, all_users: bool = False) -> "SweepList":
        """Your sweeps (an admin's ``all_users=True``: everyone's), as ``granlab list``."""
        return SweepList(Sweep(self, s.id, info=s)
                         for page in self._pages("ListSweeps", pb.ListSweepsRequest(all_users=bool(all_users)))
                         for s in page.sweeps)

    def jobs(self, sweep=None, status: Optional[str] = None) -> "JobList":
        """The jobs of a sweep (a ``Sweep`` or its id), or with ``sweep=None`` all of
        yours (an admin: every job); ``status`` ("queued", "running", "done",
        "failed", "cancelled") filters."""
        sid = 0 if sweep is None else _id_of(sweep, "sweep")
        st = pb.JOB_STATUS_UNSPECIFIED
        if status is not None:
            if status not in _STATUS_ENUM:
                raise UsageError(f"status: {status!r} is not one of {', '.join(_STATUS_ENUM)}")
            st = _STATUS_ENUM[status]
        return JobList(Job(self, j) for page in self._pages("ListJobs", pb.ListJobsRequest(sweep_id=sid, status=st))
                       for j in page.jobs)

    def cancel(self, sweep=None, job=None) -> int:
        """Cancels a sweep's (or one job's) queued and running jobs, as ``granlab
        cancel``; returns how many were cancelled. With both, the job must belong
        to the sweep. Finished jobs keep their results."""
        if sweep is None and job is None:
            raise UsageError("cancel: give a sweep, or job=")
        req = pb.CancelRequest()
        if job is not None:
            req.job_id = _id_of(job, "job")
            if sweep is not None:
                sid = _id_of(sweep, "sweep")
                if req.job_id not in {j.id for j in self.jobs(sid)}:
                    raise UsageError(f"job {req.job_id} is not part of sweep {sid}")
        else:
            req.sweep_id = _id_of(sweep, "sweep")
        return self._call("Cancel", req).cancelled

    def table(self, kind: str, sweep=None, job=None) -> pd.DataFrame:
        """``granlab table KIND --sweep ID | --job ID`` as a DataFrame (the CSV's columns)."""
        sid = 0 if sweep is None else _id_of(sweep, "sweep")
        jid = 0 if job is None else _id_of(job, "job")
        if kind in ("mohr", "bulk"):
            if jid:
                raise UsageError(f"job: the {kind} table is per sweep; give sweep=")
            if not sid:
                raise UsageError(f"table {kind}: sweep= is required")
        elif (sid > 0) == (jid > 0):
            raise UsageError(f"table {kind}: give sweep= or job= (one of them)")
        return self._table(kind, sid, jid)


class SweepList(list):
    """A list of ``Sweep``; ``to_frame()`` gives ``granlab list --format csv``'s table."""

    COLUMNS = ["id", "name", "owner", "jobs", "queued", "running", "done", "failed", "cancelled", "created"]

    def to_frame(self) -> pd.DataFrame:
        rows = []
        for s in self:
            i = s._info
            rows.append([i.id, i.name, i.owner, i.jobs, i.queued, i.running, i.done, i.failed, i.cancelled,
                         i.created_at])
        return _tables.frame(self.COLUMNS, rows)


class JobList(list):
    """A list of ``Job``; ``to_frame()`` gives one row per job (its parameters and progress)."""

    COLUMNS = ["job_id", "sweep_id", "status", "mu", "polydispersity", "angularity", "rotation", "seed", "cycle",
               "cycles_planned", "states_done", "attempts", "wall_s", "worker_host", "error", "scene_hash",
               "code_version", "physics_version", "worker_build"]

    def to_frame(self) -> pd.DataFrame:
        return _tables.frame(self.COLUMNS, [[getattr(j, "id" if c == "job_id" else c) for c in self.COLUMNS]
                                            for j in self])


class Sweep:
    """A sweep on the server. ``id`` is its number; ``counts`` the job totals as last
    seen (``refresh()``, ``wait()`` and ``watch()`` update them)."""

    def __init__(self, client: Client, sweep_id: int, *, info=None, submitted: Optional[int] = None,
                 known: Optional[int] = None):
        self.client = client
        self.id = int(sweep_id)
        self.submitted_jobs = submitted  # from submit(): jobs in the sweep
        self.known_jobs = known          # from submit(): of which already known (reused, not run again)
        self._info = info

    def __repr__(self) -> str:
        if self._info is None:
            return f"<granlab.Sweep {self.id}>"
        c = self.counts
        return (f"<granlab.Sweep {self.id} {self.name!r}: {c.done}/{c.jobs} done, {c.running} running, "
                f"{c.queued} queued, {c.failed} failed, {c.cancelled} cancelled>")

    def refresh(self) -> "Sweep":
        """Fetches the sweep's current totals."""
        self._info = self.client._call("GetSweep", pb.GetSweepRequest(sweep_id=self.id))
        return self

    def _get(self):
        if self._info is None:
            self.refresh()
        return self._info

    @property
    def name(self) -> str:
        return self._get().name

    @property
    def owner(self) -> str:
        return self._get().owner

    @property
    def created_at(self) -> str:
        return self._get().created_at

    @property
    def counts(self) -> SweepCounts:
        return SweepCounts.of(self._get())

    @property
    def finished(self) -> bool:
        return self.counts.finished

    @property
    def spec(self) -> dict:
        """The sweep's axes as submitted (``SweepSpec`` fields; ``base_scene`` a dict)."""
        s = self._get().spec
        out = {"name": s.name, "mu": list(s.mu), "polydispersity": list(s.polydispersity),
               "angularity": list(s.angularity), "rotation": list(s.rotation), "seeds": s.seeds,
               "first_seed": s.first_seed, "cycles": s.cycles, "until_stationary": s.until_stationary,
               "base_scene": json.loads(s.base_scene_json) if s.base_scene_json else {}}
        return out

    def jobs(self, status: Optional[str] = None) -> JobList:
        return self.client.jobs(self, status=status)

    def cancel(self) -> int:
        return self.client.cancel(sweep=self)

    def table(self, kind: str = "mohr") -> pd.DataFrame:
        """``"mohr"`` or ``"bulk"``: one row per (mu, polydispersity, angularity, rotation)
        with ``<q>_mean`` / ``<q>_std`` over finished seeds and ``jobs_done`` /
        ``jobs_total``; ``"cycles"`` / ``"states"``: the raw rows."""
        return self.client.table(kind, sweep=self)

    def cycles(self) -> pd.DataFrame:
        """Every cycle row of every job, with the job's parameters."""
        return self.client.table("cycles", sweep=self)

    def states(self) -> pd.DataFrame:
        """Every relaxed state of every job, with the job's parameters."""
        return self.client.table("states", sweep=self)

    def wait(self, timeout: Optional[float] = None) -> "Sweep":
        """Blocks until no job is queued or running (``TimeoutError`` after ``timeout`` s)."""
        return self.watch(progress=None, timeout=timeout)

    def watch(self, progress="auto", file=None, timeout: Optional[float] = None) -> "Sweep":
        """Shows the sweep's progress until it ends, as ``granlab watch``: a tqdm bar
        where tqdm is installed (``progress="auto"``; a widget in a notebook), else
        one line per change (``progress="text"``); ``file`` defaults to stderr for
        tqdm, stdout for text. Reconnects if the server restarts. Returns the sweep."""
        display = _progress.make(progress, self.id, self._info.name if self._info is not None else "", file)
        jobs: Dict[int, Job] = {}

        def update():
            if display is not None:
                display.set_name(self._info.name)
                display.update(self.counts, list(jobs.values()))

        try:
            self._follow(jobs, update, timeout)
        finally:
            if display is not None and self._info is not None:
                display.close(self.counts)
        return self

    def _follow(self, jobs: Dict[int, "Job"], update, timeout: Optional[float]) -> None:
        client = self.client
        deadline = None if timeout is None else time.monotonic() + float(timeout)
        backoff, ever_connected, polling = 0.5, False, False

        def remaining() -> Optional[float]:
            if deadline is None:
                return None
            left = deadline - time.monotonic()
            if left <= 0:
                c = self.counts
                raise TimeoutError(f"sweep {self.id} has not finished after {timeout} s: {c.done}/{c.jobs} done, "
                                   f"{c.running} running, {c.queued} queued")
            return left

        def pause(err: grpc.RpcError) -> None:
            nonlocal backoff
            if not ever_connected or err.code() not in _TRANSIENT:
                raise client._error(err) from None
            left = remaining()
            time.sleep(backoff if left is None else min(backoff, left))
            backoff = min(backoff * 2, 5.0)

        while True:
            # A snapshot first: the stream may carry only changes.
            try:
                t = client.connection.timeout_s if deadline is None else min(client.connection.timeout_s,
                                                                             max(remaining(), 0.001))
                info = client._stub.GetSweep(pb.GetSweepRequest(sweep_id=self.id), timeout=t,
                                             metadata=client._metadata)
                listed = []
                request = pb.ListJobsRequest(sweep_id=self.id)
                while True:
                    page = client._stub.ListJobs(request, timeout=t, metadata=client._metadata)
                    listed.extend(page.jobs)
                    if not page.next_page_token:
                        break
                    request.page_token = page.next_page_token
            except grpc.RpcError as e:
                pause(e)
                continue
            ever_connected = True
            self._info = info
            for j in listed:
                jobs[j.id] = Job(client, j)
            update()
            if self.counts.finished:
                return
            remaining()
            if polling:
                left = remaining()
                time.sleep(2.0 if left is None else min(2.0, left))
                continue
            call = client._stub.Watch(pb.WatchRequest(sweep_id=self.id), timeout=remaining(),
                                      metadata=client._metadata)
            try:
                for ev in call:
                    backoff = 0.5
                    if ev.HasField("sweep"):
                        self._info = ev.sweep
                    for j in ev.jobs:
                        jobs[j.id] = Job(client, j)
                    update()
                    # Trust the event's flag: a large sweep's end may span several events.
                    if ev.finished:
                        call.cancel()
                        return
            except grpc.RpcError as e:
                if e.code() == grpc.StatusCode.UNIMPLEMENTED:
                    polling = True  # an older server: poll
                    continue
                if e.code() == grpc.StatusCode.DEADLINE_EXCEEDED and deadline is not None:
                    remaining()  # raises TimeoutError once the caller's time is up
                pause(e)
            # The server closed the stream: take a new snapshot and resubscribe.


class Job:
    """One job (one scene and seed). Attributes as in ``granlab show job``; its
    parameters ``mu``, ``polydispersity``, ``angularity``, ``rotation``, ``seed``
    come from its scene (``scene``, a dict of every key)."""

    def __init__(self, client: Client, msg):
        self.client = client
        self._set(msg)

    # The Job message's fields kept as they are.
    _COPIED = ("id", "sweep_id", "seed", "scene_json", "scene_hash", "attempts", "worker_host", "states_done",
               "cycle", "cycles_planned", "error", "eps_yy", "sigma_yy_mpa", "eta_s", "code_version", "wall_s",
               "physics_version", "worker_build")

    def _set(self, m) -> None:
        for name in self._COPIED:
            setattr(self, name, getattr(m, name))
        self.status = STATUS_NAMES.get(m.status, "unknown")
        try:
            self.scene = json.loads(m.scene_json) if m.scene_json else {}
        except ValueError:
            self.scene = {}

    mu = property(lambda self: self.scene.get("mu", math.nan))
    polydispersity = property(lambda self: self.scene.get("polydispersity", math.nan))
    angularity = property(lambda self: self.scene.get("angularity", math.nan))
    rotation = property(lambda self: self.scene.get("rotation"))

    def params_label(self) -> str:
        rot = {True: "on", False: "off"}.get(self.rotation, "?")
        return (f"mu={_values.format_double(self.mu)} delta={_values.format_double(self.polydispersity)} "
                f"beta={_values.format_double(self.angularity)} rot={rot} seed={self.seed}")

    def __repr__(self) -> str:
        return f"<granlab.Job {self.id} {self.status} {self.params_label()}>"

    def refresh(self) -> "Job":
        self._set(self.client._call("GetJob", pb.GetJobRequest(job_id=self.id)))
        return self

    def states(self) -> pd.DataFrame:
        """The job's relaxed states (``granlab table states --job ID``)."""
        return self.client.table("states", job=self)

    def cycles(self) -> pd.DataFrame:
        """The job's cycle rows (``granlab table cycles --job ID``)."""
        return self.client.table("cycles", job=self)

    def rows(self, kind: str, index: int = -1) -> List[dict]:
        """The JSON rows the worker reported: ``kind`` "state", "cycle", "snapshot"
        or "job"; ``index`` >= 0 one of them (a state index or cycle number)."""
        return [parse_row(r.json, f"job {self.id} {kind} {r.index}")
                for r in self.client._rows(self.id, kind, index) if r.json]

    def result(self) -> Optional[dict]:
        """The final "job" row (limit cycle, totals), or None while it runs."""
        rows = self.rows("job")
        return rows[0] if rows else None

    def snapshots(self) -> pd.DataFrame:
        """Which snapshots the job has: ``index`` (state), ``cycle``, ``label``."""
        heads = [[r.index, r.cycle, r.label] for r in self.client._rows(self.id, "snapshot", -1)]
        return _tables.frame(["index", "cycle", "label"], heads)

    def snapshot(self, which=None, cycle: Optional[int] = None) -> Snapshot:
        """Positions, radii and contacts of one pictured state as numpy arrays.

        ``which``: a state index, or a label "start" (the deposit), "final_load"
        (a cycle's last loading state), "end" (a cycle's last state) - the last
        one of that label, or of ``cycle``; None: the last "final_load"."""
        heads = [{"index": r.index, "cycle": r.cycle, "label": r.label}
                 for r in self.client._rows(self.id, "snapshot", -1)]
        h = pick_snapshot(heads, which, cycle, self.id)
        rows = self.rows("snapshot", h["index"])
        return Snapshot.from_row(self.id, rows[0])

    def histograms(self, state: int) -> Histograms:
        """The contact-angle and overlap counts of state ``state`` (its index)."""
        if isinstance(state, bool) or not isinstance(state, numbers.Integral) or state < 0:
            raise UsageError(f"state: {state!r} is not a state index (0, 1, 2, ...)")
        rows = self.rows("state", int(state))
        return Histograms.from_state_row(self.id, rows[0])

