# What the gRPC clients (the CLI, the worker's serve adapter) share: the
# channel's credentials.
add_library(granlab_rpc STATIC channel.cc)
target_include_directories(granlab_rpc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(granlab_rpc PUBLIC gRPC::grpc++ granlab_common)
