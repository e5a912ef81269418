# granlab-server: gRPC services, SQLite store, job queue, auth, local pool.
# The library holds everything but main.cc, so the tests link the real thing.
add_library(granlab_server_lib STATIC
  auth.cc
  activity.cc
  auth_failures.cc
  log_text.cc
  pool.cc
  queue.cc
  records.cc
  schema.cc
  rpc_core.cc
  server.cc
  sqlite.cc
  store.cc
  store_db.cc
  store_fault.cc
  store_lease.cc
  store_reports.cc
  store_sweeps.cc
  store_tables.cc
  store_tokens.cc
  sweep.cc
  tables.cc
  token_gate.cc
  unix_listener.cc
  user_service.cc
  worker_service.cc)
# Includes are "server/x.h" from the source root, like the core's "dem/x.h".
target_include_directories(granlab_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(granlab_server_lib PUBLIC
  granlab_dem granlab_proto SQLite::SQLite3 spdlog::spdlog OpenSSL::Crypto Threads::Threads)

add_subdirectory(http)

add_executable(granlab-server main.cc)
# CLI11 is slow to compile: only main.cc sees it.
target_link_libraries(granlab-server PRIVATE granlab_server_lib granlab_dashboard CLI11::CLI11)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
