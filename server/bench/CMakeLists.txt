# granlab-service-bench: load test of granlab-server on loopback with real
# processes (a server child, fake workers speaking the real Worker RPCs, and
# clients). CLI11 only in main.cc, like the other executables.
add_executable(granlab-service-bench main.cc service_bench.cc bench_load.cc bench_process.cc)
target_link_libraries(granlab-service-bench PRIVATE
  granlab_dem granlab_proto gRPC::grpc++ SQLite::SQLite3 nlohmann_json::nlohmann_json Threads::Threads CLI11::CLI11)
