# The DEM library: physics, measurement and fits; nothing of the service
# (no gRPC, no SQLite, no jobs: docs/architecture.md, "Layers").
file(GLOB GRANLAB_DEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(granlab_dem STATIC ${GRANLAB_DEM_SOURCES})
target_include_directories(granlab_dem PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(granlab_dem PUBLIC granlab_common nlohmann_json::nlohmann_json Eigen3::Eigen OpenSSL::Crypto)
# The force loop's first pass, vectorised for AVX-512 in its own translation
# unit; chosen at run time only on CPUs that have it (dem/forces_dispatch.cc).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-march=x86-64-v4 -mprefer-vector-width=512" GRANLAB_CAN_AVX512)
if(GRANLAB_CAN_AVX512 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set_source_files_properties(forces_avx512.cc PROPERTIES
    COMPILE_OPTIONS "-march=x86-64-v4;-mprefer-vector-width=512")
  set_property(SOURCE forces_avx512.cc forces_dispatch.cc APPEND PROPERTY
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
  set_source_files_properties(forces_avx2.cc PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3;-fno-trapping-math")
  set_property(SOURCE forces_avx2.cc forces_dispatch.cc APPEND PROPERTY
    COMPILE_DEFINITIONS GRANLAB_AVX2_KERNEL=1)
endif()

add_subdirectory(bench)

