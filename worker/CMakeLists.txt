# The DEM core: no gRPC, no SQLite (docs/architecture.md, The core knows
# nothing of the service).
file(GLOB GRANLAB_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cc)
set(GRANLAB_VERSION_CC ${CMAKE_CURRENT_BINARY_DIR}/version.cc)
add_custom_target(granlab_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/version.cc.in
          -DOUT=${GRANLAB_VERSION_CC} -DPROJECT_VERSION=${PROJECT_VERSION} -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake
  BYPRODUCTS ${GRANLAB_VERSION_CC}
  COMMENT "Code version (git describe)")
add_library(granlab_core STATIC ${GRANLAB_CORE_SOURCES} ${GRANLAB_VERSION_CC})
add_dependencies(granlab_core granlab_version)
target_include_directories(granlab_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(granlab_core PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen OpenSSL::Crypto)
# The force loop's first pass, vectorised for AVX-512 in its own translation
# unit; chosen at run time only on CPUs that have it (core/forces_dispatch.cc).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-march=x86-64-v4 -mprefer-vector-width=512" GRANLAB_CAN_AVX512)
if(GRANLAB_CAN_AVX512 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(core/forces_avx512.cc PROPERTIES
    COMPILE_OPTIONS "-march=x86-64-v4;-mprefer-vector-width=512")
  set_property(SOURCE core/forces_avx512.cc core/forces_dispatch.cc APPEND PROPERTY
    COMPILE_DEFINITIONS GRANLAB_AVX512_KERNEL=1)
endif()
# The same pass for AVX2-only CPUs (AMD Zen 2/3, older Intel). Without masked
# vector ops GCC will only if-convert the pass's selects when it may evaluate
# both arms (-fno-trapping-math: no FP traps are enabled here); the bitwise
# kernel test (tests/worker/test_force_kernels.cc) shows the bits are the
# scalar loop's. GCC's emulated gathers beat vgatherdpd on Zen 3 (3.9e7 vs
# 3.1e7 particle-steps/s), so the default tuning stays.
check_cxx_compiler_flag("-march=x86-64-v3" GRANLAB_CAN_AVX2)
if(GRANLAB_CAN_AVX2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(core/forces_avx2.cc PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3;-fno-trapping-math")
  set_property(SOURCE core/forces_avx2.cc core/forces_dispatch.cc APPEND PROPERTY
    COMPILE_DEFINITIONS GRANLAB_AVX2_KERNEL=1)
endif()

add_subdirectory(bench)

add_executable(granlab-worker main.cc)
target_link_libraries(granlab-worker PRIVATE granlab_core CLI11::CLI11)

# The service adapter (`granlab-worker serve`): gRPC lives here, in its own
# small library, never in granlab_core. granlab_proto is defined later (the
# top level adds proto/ after worker/), which target_link_libraries allows; a
# if(TARGET granlab_proto) here would still be false, so test the option.
if(NOT GRANLAB_CORE_ONLY)
  add_library(granlab_worker_serve STATIC serve.cc serve_control.cc job_run.cc rpc_client.cc)
  target_include_directories(granlab_worker_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(granlab_worker_serve PUBLIC granlab_core PRIVATE granlab_proto Threads::Threads)
  target_link_libraries(granlab-worker PRIVATE granlab_worker_serve)
  target_compile_definitions(granlab-worker PRIVATE GRANLAB_WITH_SERVE=1)
endif()
