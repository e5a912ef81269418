"""granlab.v1: the generated gRPC stubs land here at build or install time
(granlab_pb2.py, granlab_pb2_grpc.py); they are never checked in."""
