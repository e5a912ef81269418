"""The Python client against a real granlab-server with real workers (conftest.py)."""

from __future__ import annotations

import csv
import io
import json
import math
import socket
import sqlite3

import grpc
import numpy as np
import pandas as pd
import pytest

import granlab
import granlab.store
from granlab._values import parse_values
from conftest import SWEEP_CLI, SWEEP_KW, TINY

# ----------------------------------------------------------------- helpers


def assert_matches_csv(df: pd.DataFrame, text: str) -> None:
    """df equals the CLI's --format csv output cell by cell: same columns in the
    same order, same rows, every number the same double, flags and ids typed."""
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    assert list(df.columns) == header
    assert len(df) == len(body) > 0
    for i, r in enumerate(body):
        assert len(r) == len(header)
        for col, cell in zip(header, r):
            v = df[col].iat[i]
            dtype = df[col].dtype
            where = f"row {i} column {col}: {v!r} vs CLI {cell!r}"
            if cell == "":
                assert pd.isna(v), where
            elif pd.api.types.is_bool_dtype(dtype):
                assert cell in ("true", "false") and bool(v) is (cell == "true"), where
            elif pd.api.types.is_integer_dtype(dtype):
                assert int(v) == int(cell), where
            elif pd.api.types.is_float_dtype(dtype):
                assert v == float(cell), where  # exact: the same double
            else:
                assert v == cell, where


def cli_csv(server, *args) -> str:
    r = server.cli(*args, "--format", "csv")
    assert r.returncode == 0, r.stderr
    return r.stdout


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ----------------------------------------------------------------- submit, wait, watch


def test_submit_and_wait(finished_sweep, client):
    s = finished_sweep
    assert (s.submitted_jobs, s.known_jobs) == (4, 0)
    assert s.counts == granlab.SweepCounts(jobs=4, queued=0, running=0, done=4, failed=0, cancelled=0)
    assert s.finished and s.name == "python test" and s.owner == "local"
    jobs = s.jobs()
    assert sorted((j.mu, j.seed) for j in jobs) == [(0.2, 1), (0.2, 2), (0.4, 1), (0.4, 2)]
    assert all(j.status == "done" and j.polydispersity == 0.5 and j.rotation is False for j in jobs)
    assert all(j.scene["width_rmax"] == 10 and j.scene["cycles"] == 1 for j in jobs)
    assert client.sweep(s.id).counts.done == 4
    assert s.spec["mu"] == [0.2, 0.4] and s.spec["base_scene"] == TINY
    # The text display ends as `granlab watch` does.
    last = s.watch_output.strip().splitlines()[-1]
    assert last == f"sweep {s.id} finished: 4 done, 0 failed, 0 cancelled (of 4 jobs)"
    assert f'sweep {s.id} "python test"  100%  4/4 done, 0 running, 0 queued' in s.watch_output
    assert s.watch_seconds < 90


def test_watch_with_tqdm(finished_sweep):
    pytest.importorskip("tqdm")
    out = io.StringIO()
    finished_sweep.watch(progress="tqdm", file=out)
    text = out.getvalue()
    assert f"sweep {finished_sweep.id} python test" in text and "4.0/4 jobs" in text and "4/4 done" in text


def test_the_cli_knows_the_same_jobs(server, finished_sweep, client):
    """The same sweep from the CLI, and from Python in the CLI's range syntax,
    expands to the same scenes: every job is already known."""
    r = server.cli("submit", "--name", "cli twin", *SWEEP_CLI)
    assert r.returncode == 0, r.stderr
    assert "4 jobs (all already known from earlier sweeps: reused, not run again)" in r.stdout
    twin = client.submit(**dict(SWEEP_KW, mu="0.2:0.4:0.2", name="range twin"))
    assert (twin.submitted_jobs, twin.known_jobs) == (4, 4)
    assert sorted(j.id for j in twin.wait(timeout=30).jobs()) == sorted(j.id for j in finished_sweep.jobs())
    # The cycle count from the scene travels in the spec, as the CLI sends it.
    kw = {k: v for k, v in SWEEP_KW.items() if k != "cycles"}
    from_scene = client.submit(**dict(kw, scene=dict(TINY, cycles=1), name="cycles in the scene"))
    assert from_scene.known_jobs == 4 and from_scene.spec["cycles"] == 1 and from_scene.spec["base_scene"] == TINY


@pytest.mark.parametrize("text", ["0.1:1.0:0.1", "0:1:0.05", "1e-3:5e-3:1e-3", "0.3:0.1:-0.1", "0.1,0.25:0.45:0.1"])
def test_ranges_are_the_clis_doubles(server, text):
    r = server.cli("submit", "--dry-run", "--mu", text, server=False)
    assert r.returncode == 0, r.stderr
    cli_values = json.loads(r.stdout.split("as a --sweep file:\n", 1)[1])["mu"]
    assert parse_values("mu", text) == cli_values  # exact doubles


# ----------------------------------------------------------------- DataFrames = the CLI's CSV


@pytest.mark.parametrize("kind", ["mohr", "bulk", "cycles", "states"])
def test_sweep_tables_equal_cli_csv(server, finished_sweep, kind):
    df = finished_sweep.table(kind)
    assert_matches_csv(df, cli_csv(server, "table", kind, "--sweep", str(finished_sweep.id)))
    if kind in ("cycles", "states"):
        assert_matches_csv(getattr(finished_sweep, kind)(), cli_csv(server, "table", kind, "--sweep",
                                                                     str(finished_sweep.id)))


def test_table_types_allow_groupby(finished_sweep):
    mohr = finished_sweep.table("mohr")
    assert mohr.dtypes["mu"] == np.float64 and mohr.dtypes["rotation"] == np.bool_
    assert mohr.dtypes["jobs_done"] == np.int64 and list(mohr.jobs_done) == [2, 2]
    states = finished_sweep.states()
    assert states.dtypes["idx"] == np.int64 and states.dtypes["converged"] == np.bool_
    assert set(states.phase) == {"load", "unload"}
    # The mean over seeds of the cycle rows is the table's mean (one cycle: it is the limit-or-last).
    per_point = finished_sweep.cycles().groupby(["mu", "rotation"]).mu_m.mean()
    assert np.allclose(per_point.values, mohr.mu_m_mean.values, rtol=1e-12)


def test_job_tables_equal_cli_csv(server, finished_sweep):
    job = finished_sweep.jobs()[1]
    assert_matches_csv(job.states(), cli_csv(server, "table", "states", "--job", str(job.id)))
    assert_matches_csv(job.cycles(), cli_csv(server, "table", "cycles", "--job", str(job.id)))


def test_sweep_list_equals_cli_csv(server, finished_sweep, client):
    df = client.sweeps().to_frame()
    listed = cli_csv(server, "list")
    ids = list(df.id)
    assert finished_sweep.id in ids
    assert_matches_csv(df, listed)


# ----------------------------------------------------------------- snapshots and histograms


def test_snapshot_and_histograms(finished_sweep):
    job = finished_sweep.jobs()[0]
    heads = job.snapshots()
    assert list(heads.label) == ["start", "final_load", "end"] and heads["index"].iat[0] == 0
    sn = job.snapshot("final_load")
    assert sn.index == heads["index"].iat[1] and sn.label == "final_load" and sn.cycle == 1
    n, m = len(sn.radii), len(sn.fn)
    assert sn.positions.shape == (n, 2) and sn.group.shape == (n,) and set(np.unique(sn.group)) <= {0, 1, 2}
    assert sn.contacts.shape == (m, 2) and sn.ft.shape == (m,) and m > 0
    assert sn.contacts.min() >= 0 and sn.contacts.max() < n and (sn.radii > 0).all()
    np.testing.assert_array_equal(job.snapshot(int(sn.index)).positions, sn.positions)
    assert job.snapshot().index == sn.index  # default: the last final loading state
    assert job.snapshot("end").index == heads["index"].iat[2]

    state = job.rows("state", int(sn.index))[0]
    assert (sn.group == 0).sum() // sn.particles_per_body == state["grains"]
    # Format 2: what an export needs, per particle, contact and grain, as the state counts them.
    assert sn.format == 2 and sn.velocities.shape == (n, 2) and sn.spin.shape == (n,)
    assert sn.overlap.shape == (m,) and sn.sliding.dtype == bool and (sn.overlap >= 0).all()
    assert len(sn.grain_contacts) == state["grains"] and sn.grain_rattler.sum() == state["rattlers"]
    assert math.isclose(sn.grain_contacts.mean(), state["coordination"], rel_tol=1e-12)
    h = job.histograms(int(sn.index))
    assert len(h.angle_counts) == job.scene["angle_bins"] and len(h.overlap_counts) == job.scene["overlap_bins"]
    assert h.angle_counts.sum() == state["contacts"]
    # Overlapping contacts only: touching ones (xi ~ 0) may count in Z and the angles alone.
    assert 0 < h.overlap_counts.sum() + h.overlap_overflow <= state["contacts"]
    p = h.angle_counts[h.angle_counts > 0] / h.angle_counts.sum()
    assert math.isclose(-(p * np.log(p)).sum(), state["entropy"], rel_tol=1e-9)
    assert h.angles["lo"].iat[0] == -90.0 and h.angles["hi"].iat[-1] == 90.0 and h.overlaps["hi"].iat[-1] == 0.3

    with pytest.raises(granlab.UsageError, match=r"snapshot 'final_load' of cycle 7: job \d+ has none"):
        job.snapshot("final_load", cycle=7)
    with pytest.raises(granlab.RefusedError) as e:
        job.histograms(100000)
    assert e.value.code == grpc.StatusCode.NOT_FOUND


# ----------------------------------------------------------------- errors name the field


@pytest.mark.parametrize("kw, field, message", [
    (dict(mu=[0.2, -1]), "spec.mu[1]", "spec.mu[1] = -1: scene field 'mu' = -1: must be finite and in [0, 10]"),
    (dict(mu=[0.2, 0.2]), "spec.mu[1]", "spec.mu[1] = 0.2: duplicate of mu[0]"),
    (dict(seeds=5000), "spec.seeds", "spec.seeds = 5000: must be in [1, 1000] (0 means 1)"),
    (dict(scene=dict(TINY, widht_rmax=3)), "spec.base_scene_json",
     "spec.base_scene_json = (text): unknown scene field 'widht_rmax' (see `granlab-worker fields`)"),
    (dict(scene=dict(TINY, height_rmax=5)), "spec.base_scene_json",
     "spec.base_scene_json = (text): scene field 'height_rmax' = 5: must exceed 2 * piston_rmax + 4 = 12 to "
     "leave a sample"),
])
def test_bad_field_raises_with_its_name(client, kw, field, message):
    args = dict(mu=0.3, scene=TINY, cycles=1)
    args.update(kw)
    with pytest.raises(granlab.RefusedError) as e:
        client.submit(**args)
    err = e.value
    assert type(err) is granlab.RefusedError and err.code == grpc.StatusCode.INVALID_ARGUMENT
    assert err.message == message and err.field == field
    assert str(err) == "rejected by the server: " + message


def test_local_errors_are_the_clis(server, client):
    """What the CLI refuses before sending (exit 2), Python refuses as UsageError
    with the CLI's message (the option named as the argument)."""
    for py, cli in [(dict(mu="0.2:x"), ["--mu", "0.2:x"]), (dict(delta="0.5,,0.6"), ["--delta", "0.5,,0.6"]),
                    (dict(rotation="sometimes"), ["--rotation", "sometimes"]),
                    (dict(mu="0.1:0.3:0"), ["--mu", "0.1:0.3:0"]), (dict(mu="0.1,0.1"), ["--mu", "0.1,0.1"])]:
        with pytest.raises(granlab.UsageError) as e:
            client.submit(**py)
        r = server.cli("submit", *cli)
        assert r.returncode == 2
        assert r.stderr.strip() == "granlab: --" + str(e.value)
    with pytest.raises(granlab.UsageError, match=r"^cycles: 0 is not a positive number"):
        client.submit(mu=0.2, cycles=0)
    with pytest.raises(granlab.UsageError, match=r"^scene: not valid as JSON"):
        client.submit(mu=0.2, scene={"width_rmax": float("nan")})


# ----------------------------------------------------------------- users and tokens


def test_a_user_cannot_see_another_users_sweep(server, finished_sweep, monkeypatch):
    alice = granlab.connect(server=server.address, token=server.token_add("alice"))
    bob_token = server.token_add("bob")
    bob = granlab.connect(server=server.address, token=bob_token)
    mine = alice.submit(**dict(SWEEP_KW, name="alice's"))  # the same jobs: known, nothing to run
    assert mine.known_jobs == 4 and mine.wait(timeout=30).counts.done == 4
    assert [s.id for s in alice.sweeps()] == [mine.id] and alice.sweeps()[0].owner == "alice"
    assert mine.id not in [s.id for s in bob.sweeps()] and len(bob.sweeps()) == 0

    denied = f"sweep {mine.id} belongs to another user"
    for call in (lambda: bob.sweep(mine.id), lambda: bob.jobs(mine.id), lambda: bob.table("mohr", sweep=mine.id),
                 lambda: bob.table("states", sweep=mine.id), lambda: bob.cancel(mine.id),
                 lambda: granlab.Sweep(bob, mine.id).wait(timeout=10)):
        with pytest.raises(granlab.AuthError) as e:
            call()
        assert type(e.value) is granlab.AuthError and e.value.code == grpc.StatusCode.PERMISSION_DENIED
        assert e.value.message == denied and str(e.value) == "permission denied: " + denied
    job = mine.jobs()[0]
    with pytest.raises(granlab.AuthError, match=f"job {job.id} belongs to another user's sweep"):
        bob.job(job.id).states()
    with pytest.raises(granlab.AuthError, match="only an admin may list other users' sweeps"):
        bob.sweeps(all_users=True)

    # The token from GRANLAB_TOKEN, as the CLI takes it; the CLI is refused the same way (exit 4).
    monkeypatch.setenv("GRANLAB_TOKEN", bob_token)
    with pytest.raises(granlab.AuthError, match=denied):
        granlab.connect(server=server.address).sweep(mine.id)
    r = server.cli("show", "sweep", str(mine.id), env={"GRANLAB_TOKEN": bob_token})
    assert r.returncode == 4 and denied in r.stderr

    with pytest.raises(granlab.AuthError) as e:
        granlab.connect(server=server.address, token="glt_not-a-real-token").sweeps()
    assert e.value.code == grpc.StatusCode.UNAUTHENTICATED and e.value.message == "unknown or revoked token"


# ----------------------------------------------------------------- finding the server, as the CLI does


def test_unreachable(server):
    addr = f"127.0.0.1:{free_port()}"
    with pytest.raises(granlab.UnreachableError) as e:
        granlab.connect(server=addr, timeout=5).sweeps()
    assert type(e.value) is granlab.UnreachableError and e.value.code == grpc.StatusCode.UNAVAILABLE
    assert isinstance(e.value, ConnectionError) and str(e.value).startswith(f"cannot reach the granlab server at {addr}")
    assert server.cli("list", "--server", addr).returncode == 3


def _outcome(fn) -> int:
    """The CLI's exit code for what fn() did."""
    try:
        fn()
        return 0
    except granlab.RefusedError:
        return 1
    except granlab.UsageError:
        return 2
    except granlab.UnreachableError:
        return 3
    except granlab.AuthError:
        return 4


@pytest.mark.parametrize("config, env, arg, expect", [
    ({"server": "GOOD"}, {}, None, 0),                                      # the config file's server
    ({"server": "GOOD"}, {"GRANLAB_SERVER": "DEAD"}, None, 3),              # the environment beats the file
    ({"server": "DEAD"}, {"GRANLAB_SERVER": "DEAD"}, "GOOD", 0),            # the argument beats both
    ({"server": "GOOD", "token": "glt_bad"}, {}, None, 4),                  # the file's token is sent
    ({"server": "GOOD", "token": "glt_bad"}, {"GRANLAB_TOKEN": "BOB"}, None, 0),  # GRANLAB_TOKEN beats it
    ({"server": "GOOD", "tls": True}, {}, None, 3),                         # tls from the file: no TLS server
    ("{not json", {}, "GOOD", 2),                                           # a malformed file: usage error
    ({"server": "GOOD", "colour": "red"}, {}, None, 2),                     # an unknown key: usage error
    ({"token": "has space"}, {"GRANLAB_SERVER": "GOOD"}, None, 2),          # a token with a blank
    ({"server": "REMOTE", "token": "glt_x"}, {}, None, 2),                  # a clear-text token off this machine
])
def test_connect_finds_server_and_token_as_the_cli(server, monkeypatch, config, env, arg, expect):
    good, dead = server.address, f"127.0.0.1:{free_port()}"
    bob = getattr(server, "_bob", None) or server.token_add("bob-env")
    server._bob = bob
    remote = "192.0.2.1:50551"  # TEST-NET-1: refused before anything is sent
    sub = lambda v: {"GOOD": good, "DEAD": dead, "BOB": bob, "REMOTE": remote}.get(v, v) if isinstance(v, str) else v
    cfg_dir = server.root / "xdg" / "granlab"
    cfg_dir.mkdir(parents=True, exist_ok=True)
    text = config if isinstance(config, str) else json.dumps({k: sub(v) for k, v in config.items()})
    (cfg_dir / "config.json").write_text(text)
    try:
        env = {k: sub(v) for k, v in env.items()}
        for k, v in env.items():
            monkeypatch.setenv(k, v)
        got = _outcome(lambda: granlab.connect(server=sub(arg), timeout=5).sweeps())
        args = ["list", "--timeout", "5"] + (["--server", sub(arg)] if arg else [])
        cli = server.cli(*args, env=env, server=False)
        assert (got, cli.returncode) == (expect, expect), cli.stderr
    finally:
        (cfg_dir / "config.json").unlink()


# ----------------------------------------------------------------- cancel, timeout


def test_wait_timeout_then_cancel(client):
    # A job too long to end within the timeout (5 cycles), distinct from the others (seed 99).
    s = client.submit(mu=0.3, cycles=5, scene=TINY, first_seed=99, name="to cancel")
    assert s.known_jobs == 0
    with pytest.raises(TimeoutError, match=f"sweep {s.id} has not finished after 0.3 s"):
        s.wait(timeout=0.3)
    other = client.submit(mu=0.35, cycles=1, scene=TINY, first_seed=99)
    with pytest.raises(granlab.UsageError, match=f"is not part of sweep {other.id}"):
        client.cancel(other, job=s.jobs()[0])
    assert client.cancel(other) == 1
    assert s.cancel() == 1
    assert s.wait(timeout=60).counts == granlab.SweepCounts(1, 0, 0, 0, 0, 1)
    assert [j.status for j in s.jobs()] == ["cancelled"] and s.cancel() == 0
    assert client.jobs(s, status="cancelled")[0].id == s.jobs()[0].id


# ----------------------------------------------------------------- the store, read directly


def test_store_gives_the_servers_tables(server, finished_sweep, client):
    sid = finished_sweep.id
    with granlab.store.open(server.db) as db:
        for kind in ("mohr", "bulk", "cycles", "states"):
            pd.testing.assert_frame_equal(db.table(kind, sweep=sid), finished_sweep.table(kind), check_exact=True)
        for job in finished_sweep.jobs():
            pd.testing.assert_frame_equal(db.states(job=job.id), job.states(), check_exact=True)
            pd.testing.assert_frame_equal(db.cycles(job=job), job.cycles(), check_exact=True)
            for idx in (0, 17, job.states_done - 1):
                a, b = db.histograms(job, idx), job.histograms(idx)
                np.testing.assert_array_equal(a.angle_counts, b.angle_counts)
                np.testing.assert_array_equal(a.overlap_counts, b.overlap_counts)
                assert a.overlap_overflow == b.overlap_overflow
            np.testing.assert_array_equal(db.snapshot(job).positions, job.snapshot().positions)
            assert db.rows(job, "job") == [job.result()] and db.rows(job, "cycle") == job.rows("cycle")
        listed = client.sweeps().to_frame()
        pd.testing.assert_frame_equal(db.sweeps().query("id == @sid").reset_index(drop=True),
                                      listed.query("id == @sid").reset_index(drop=True), check_exact=True)
        # The views: v_states holds the states table's columns; v_job_summary's seeds average to mohr's mean.
        states = finished_sweep.states()
        pd.testing.assert_frame_equal(db.states_view(sweep=sid)[list(states.columns)], states, check_exact=True)
        summary = db.summary(sweep=sid)
        assert list(summary.job_id) == sorted(j.id for j in finished_sweep.jobs())
        means = [summary[summary.mu == mu].mu_m.sum() / 2 for mu in (0.2, 0.4)]
        assert means == list(finished_sweep.table("mohr").mu_m_mean)  # the same sum, the same double
        # Read-only.
        with pytest.raises(sqlite3.OperationalError, match="readonly|read-only"):
            db._db.execute("DELETE FROM states")


def test_store_refuses_what_is_not_a_store(tmp_path):
    with pytest.raises(FileNotFoundError):
        granlab.store.open(tmp_path / "missing.db")
    other = tmp_path / "other.db"
    sqlite3.connect(other).execute("CREATE TABLE t (x)").connection.commit()
    with pytest.raises(granlab.UsageError, match="is not a granlab store"):
        granlab.store.open(other)
