"""The generated gRPC stubs (granlab/v1/granlab_pb2*.py), made from
proto/granlab/v1/granlab.proto at build time (CMake target granlab_python)
or at install time (pip install ./python); never checked in."""

try:
    from .v1 import granlab_pb2 as pb
    from .v1 import granlab_pb2_grpc as pb_grpc
except ImportError as e:  # pragma: no cover - a source checkout without a build
    raise ImportError(
        "granlab: the gRPC stubs granlab/v1/granlab_pb2.py are missing. Use the package from a build tree "
        "(cmake --build BUILD; PYTHONPATH=BUILD/python) or install it: pip install ./python "
        f"(cause: {e})") from e

__all__ = ["pb", "pb_grpc"]
