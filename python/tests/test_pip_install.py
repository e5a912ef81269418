"""`pip install ./python` in a virtual environment: the stubs are generated at
install time (protoc + grpc_python_plugin here: Debian has no usable
grpcio-tools) and the installed package talks to the server. Offline, so
`--no-build-isolation --no-index` with the system's setuptools, grpcio,
protobuf and pandas (`--system-site-packages`)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path



def test_pip_install_in_a_venv(tmp_path, server, finished_sweep):
    source = Path(os.environ.get("GRANLAB_SOURCE_DIR") or Path(__file__).resolve().parents[2])
    # A copy, so that the build writes nothing into the checkout.
    src = tmp_path / "src"
    shutil.copytree(source / "python", src / "python", ignore=shutil.ignore_patterns("tests", "build", "*.egg-info",
                                                                                       "__pycache__"))
    shutil.copytree(source / "proto", src / "proto")
    assert not list((src / "python").rglob("*_pb2*.py")), "generated stubs must not be in the sources"
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    py = venv / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "--no-build-isolation", "--no-index", "-q",
                        str(src / "python")], capture_output=True, text=True, env=server.env(), cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    code = ("import sys, granlab, granlab.v1.granlab_pb2 as pb\n"
            "assert granlab.__file__.startswith(sys.prefix), granlab.__file__\n"
            "assert pb.__file__.startswith(sys.prefix), pb.__file__\n"
            f"s = granlab.connect(server={server.address!r}).sweep({finished_sweep.id})\n"
            "print(s.counts.done, len(s.table('mohr')))\n")
    env = {k: v for k, v in server.env().items() if k not in ("PYTHONPATH",)}
    r = subprocess.run([str(py), "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["4", "2"]
