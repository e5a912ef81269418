add_executable(granlab-worker main.cc)
target_link_libraries(granlab-worker PRIVATE granlab_dem CLI11::CLI11)

# granlab-worker: `run` (the DEM library on one scene) and, with the service,
# `serve`.
# The service adapter (`granlab-worker serve`): gRPC lives here, in its own
# small library, never in granlab_dem. granlab_proto is defined later (the
# top level adds proto/ after worker/), which target_link_libraries allows; a
# if(TARGET granlab_proto) here would still be false, so test the option.
if(NOT GRANLAB_CORE_ONLY)
  add_library(granlab_worker_serve STATIC serve.cc serve_control.cc job_run.cc rpc_client.cc)
  target_include_directories(granlab_worker_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(granlab_worker_serve PUBLIC granlab_dem PRIVATE granlab_proto granlab_rpc Threads::Threads)
  target_link_libraries(granlab-worker PRIVATE granlab_worker_serve)
  target_compile_definitions(granlab-worker PRIVATE GRANLAB_WITH_SERVE=1)
endif()
