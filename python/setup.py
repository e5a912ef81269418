"""Builds the granlab package with its gRPC stubs, generated from
../proto/granlab/v1/granlab.proto (or $GRANLAB_PROTO_DIR/granlab/v1/granlab.proto)
while the package is built; they are never checked in.

The stubs are made by grpc_tools (the grpcio-tools package, >= 1.51) when the
build environment has it, else by `protoc` with `grpc_python_plugin` from PATH
(Debian: protobuf-compiler and protobuf-compiler-grpc). GRANLAB_STUBS=protoc
or GRANLAB_STUBS=grpc_tools forces one. pip builds in an isolated environment
that has neither grpc_tools nor network access to fetch setuptools on an
offline machine; there use `pip install --no-build-isolation ./python`.
Metadata is in pyproject.toml.
"""

import os
import shutil
import subprocess
import sys

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))
PROTO = os.path.join("granlab", "v1", "granlab.proto")


def _proto_root():
    root = os.environ.get("GRANLAB_PROTO_DIR") or os.path.join(HERE, "..", "proto")
    if not os.path.isfile(os.path.join(root, PROTO)):
        sys.exit(f"granlab: cannot find {PROTO} under {os.path.abspath(root)}: build from a granlab checkout "
                 "(pip install ./python) or set GRANLAB_PROTO_DIR to its proto/ directory")
    return os.path.abspath(root)


def _grpc_tools_usable():
    try:
        from importlib.metadata import version

        import grpc_tools.protoc  # noqa: F401
        major, minor = (int(x) for x in version("grpcio-tools").split(".")[:2])
        return (major, minor) >= (1, 51)
    except Exception:  # absent, or too old (Debian's python3-grpc-tools is 1.14)
        return False


def generate_stubs(out_dir):
    root = _proto_root()
    os.makedirs(os.path.join(out_dir, "granlab", "v1"), exist_ok=True)
    args = ["-I", root, f"--python_out={out_dir}", f"--grpc_python_out={out_dir}", os.path.join(root, PROTO)]
    mode = os.environ.get("GRANLAB_STUBS") or ("grpc_tools" if _grpc_tools_usable() else "protoc")
    if mode == "grpc_tools":
        import grpc_tools
        from grpc_tools import protoc

        include = os.path.join(os.path.dirname(grpc_tools.__file__), "_proto")
        print(f"granlab: generating the gRPC stubs with grpc_tools into {out_dir}")
        if protoc.main(["protoc", "-I", include] + args) != 0:
            sys.exit("granlab: grpc_tools.protoc failed")
        return
    if mode != "protoc":
        sys.exit(f"granlab: GRANLAB_STUBS={mode!r} is neither 'protoc' nor 'grpc_tools'")
    protoc, plugin = shutil.which("protoc"), shutil.which("grpc_python_plugin")
    if not protoc or not plugin:
        sys.exit("granlab: generating the gRPC stubs needs grpcio-tools (>= 1.51) in the build environment, or "
                 "protoc and grpc_python_plugin on PATH (Debian: apt-get install protobuf-compiler "
                 "protobuf-compiler-grpc)")
    print(f"granlab: generating the gRPC stubs with {protoc} and {plugin} into {out_dir}")
    subprocess.run([protoc, f"--plugin=protoc-gen-grpc_python={plugin}"] + args, check=True)


class build_py_with_stubs(build_py):
    def run(self):
        super().run()
        generate_stubs(self.build_lib)


setup(cmdclass={"build_py": build_py_with_stubs})
