"""Fixtures: a real granlab-server (tests/server/server_process.h does the same
in C++) with a local pool of two real workers on loopback, a fresh database,
the real CLI, and one tiny sweep submitted from Python.

Needs GRANLAB_BIN_DIR (the build's bin/, set by ctest) and the package on
PYTHONPATH (BUILD/python, set by ctest): `ctest --test-dir BUILD -L python`.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

import granlab

# A tiny scene: 10 x 20 Rmax box (about 100 grains), one cycle, ~1 s per job.
TINY = {"width_rmax": 10, "height_rmax": 20, "piston_rmax": 4}
TINY_SETS = ["--set", "width_rmax=10", "--set", "height_rmax=20", "--set", "piston_rmax=4"]
# The fixture sweep: 2 mu x 2 seeds = 4 jobs.
SWEEP_KW = dict(mu=[0.2, 0.4], delta=0.5, angularity=0, rotation="off", cycles=1, seeds=2, scene=TINY,
                name="python test")
SWEEP_CLI = ["--mu", "0.2,0.4", "--delta", "0.5", "--angularity", "0", "--rotation", "off", "--cycles", "1",
             "--seeds", "2", *TINY_SETS]


def bin_dir() -> Path:
    d = os.environ.get("GRANLAB_BIN_DIR")
    if not d:
        pytest.exit("GRANLAB_BIN_DIR is not set: run these tests with ctest (label python)", returncode=2)
    return Path(d)


class Server:
    def __init__(self, root: Path):
        self.root = root
        self.db = root / "granlab.db"
        self.log_path = root / "server.log"
        port_file = root / "port"
        bins = bin_dir()
        self.bins = bins
        self.log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            [str(bins / "granlab-server"), "serve", "--listen", "127.0.0.1:0", "--db", str(self.db), "--workers",
             "2", "--port-file", str(port_file), "--lease-seconds", "10"],
            stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=self.env())
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (port_file.exists() and port_file.read_text().strip()):
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        if not port_file.exists():
            self.stop()
            raise RuntimeError("granlab-server did not start:\n" + self.log_path.read_text())
        self.port = int(port_file.read_text().strip())
        self.address = f"127.0.0.1:{self.port}"

    def env(self, **extra) -> dict:
        """The environment with no granlab settings and the config isolated under root."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("GRANLAB_")}
        env["XDG_CONFIG_HOME"] = str(self.root / "xdg")
        env["HOME"] = str(self.root / "home")
        env.update(extra)
        return env

    def cli(self, *args, env=None, server=True) -> subprocess.CompletedProcess:
        """The real CLI; GRANLAB_SERVER is this server unless `server` is False."""
        e = self.env(**({"GRANLAB_SERVER": self.address} if server else {}))
        e.update(env or {})
        return subprocess.run([str(self.bins / "granlab"), *args], env=e, capture_output=True, text=True,
                              stdin=subprocess.DEVNULL, timeout=120)

    def token_add(self, name: str, *role: str) -> str:
        r = subprocess.run([str(self.bins / "granlab-server"), "token", "add", name, *role, "--db", str(self.db)],
                           env=self.env(), capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        return r.stdout.strip()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("granlab")
    (root / "xdg").mkdir()
    (root / "home").mkdir()
    # Python side: the same isolation as the CLI's (no user config, no env).
    saved = {k: os.environ.get(k) for k in ("XDG_CONFIG_HOME", "HOME", "GRANLAB_SERVER", "GRANLAB_TOKEN")}
    os.environ["XDG_CONFIG_HOME"] = str(root / "xdg")
    os.environ["HOME"] = str(root / "home")
    os.environ.pop("GRANLAB_SERVER", None)
    os.environ.pop("GRANLAB_TOKEN", None)
    s = Server(root)
    yield s
    s.stop()
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture(scope="session")
def client(server):
    c = granlab.connect(server=server.address)
    yield c
    c.close()


@pytest.fixture(scope="session")
def finished_sweep(server, client):
    """The tiny sweep, submitted from Python and watched (text) until it ends."""
    sweep = client.submit(**SWEEP_KW)
    out = io.StringIO()
    t0 = time.monotonic()
    sweep.watch(progress="text", file=out, timeout=120)
    sweep.watch_output = out.getvalue()
    sweep.watch_seconds = time.monotonic() - t0
    return sweep
