# A GoogleTest executable of SOURCES linked to LIB. BINS are pairs KEY
# target: GRANLAB_<KEY>_BIN is the target's path, built first. DISCOVER:
# more arguments of gtest_discover_tests.
function(granlab_gtest name)
  cmake_parse_arguments(PARSE_ARGV 1 T "" "LIB" "SOURCES;BINS;DISCOVER")
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIB} GTest::gtest_main)
  set(bins ${T_BINS})
  while(bins)
    list(POP_FRONT bins key target)
    target_compile_definitions(${name} PRIVATE GRANLAB_${key}_BIN="$<TARGET_FILE:${target}>")
    add_dependencies(${name} ${target})
  endwhile()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 ${T_DISCOVER})
endfunction()

file(GLOB_RECURSE CORE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dem/*.cc ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cc)
# Long physics runs carry the label "long" via their test name prefix Long*.
granlab_gtest(core_tests LIB granlab_dem SOURCES ${CORE_TEST_SOURCES} DISCOVER PROPERTIES TIMEOUT 900)
target_compile_definitions(core_tests PRIVATE GRANLAB_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/dem/data"
                                              GRANLAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# CLI units (argument parsing, table formatting, exit codes, progress bars).
# The tiny end-to-end accuracy study runs the real CLI and workers.
if(TARGET granlab_client_lib)
  file(GLOB CLIENT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/client/*.cc)
  granlab_gtest(client_tests LIB granlab_client_lib SOURCES ${CLIENT_TEST_SOURCES}
                BINS WORKER granlab-worker CLI granlab)
endif()

# Server: store, queue, RPCs over a real in-process server on loopback, and an
# end-to-end run of granlab-server with a local pool of real workers.
if(TARGET granlab_server_lib)
  file(GLOB SERVER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*.cc)
  granlab_gtest(server_tests LIB granlab_server_lib SOURCES ${SERVER_TEST_SOURCES}
                BINS SERVER granlab-server WORKER granlab-worker CLI granlab DISCOVER PROPERTIES TIMEOUT 600)
  # Fault tests at length (tests/server/test_faults_*.cc, FaultsLong.DISABLED_*):
  # label `long`; they run only with GRANLAB_LONG=1 in the environment
  # (`GRANLAB_LONG=1 ctest -L long`), else they report SKIPPED at once.
  foreach(t WorkersSigkilledMidJob100Trials ServerSigkilledMidSweep25Trials)
    add_test(NAME long.faults.${t}
             COMMAND server_tests --gtest_also_run_disabled_tests --gtest_filter=FaultsLong.DISABLED_${t})
    set_tests_properties(long.faults.${t} PROPERTIES LABELS long TIMEOUT 3600
                         SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  endforeach()
endif()

# Dashboard (granlab-server serve --http): the JSON API and pages of a real
# server process over a store with real rows; the headless-Chromium test
# has label `browser` and is skipped (77) without chromium.
if(TARGET granlab_dashboard)
  granlab_gtest(dashboard_tests LIB granlab_dashboard
                SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/http/test_dashboard_api.cc
                        ${CMAKE_CURRENT_SOURCE_DIR}/http/test_dashboard_tls.cc
                        ${CMAKE_CURRENT_SOURCE_DIR}/http/test_dashboard_attacks.cc
                BINS SERVER granlab-server DISCOVER PROPERTIES TIMEOUT 120)
  granlab_gtest(dashboard_browser_tests LIB granlab_dashboard
                SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/http/test_dashboard_browser.cc
                BINS SERVER granlab-server
                DISCOVER PROPERTIES LABELS browser TIMEOUT 120 SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  # The tests' HTTP client (the server is Beast's): cpp-httplib from Debian.
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  target_link_libraries(dashboard_tests PRIVATE PkgConfig::HTTPLIB)
  target_link_libraries(dashboard_browser_tests PRIVATE PkgConfig::HTTPLIB)
endif()

# Fuzzing (tests/fuzz): the scene parser and the server's request validation.
# Default build: each target's LLVMFuzzerTestOneInput replays the regression
# corpus tests/fuzz/corpus/<target> (ctest fuzz.replay.*). With GRANLAB_FUZZ
# (clang): the libFuzzer executables fuzz_scene and fuzz_request, run by
# `deploy/setup.sh fuzz` (FUZZ_SECONDS each, default 60).
if(TARGET granlab_server_lib)
  set(FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR}/fuzz)
  foreach(t scene request)
    if(GRANLAB_FUZZ)
      add_executable(fuzz_${t} ${FUZZ_DIR}/fuzz_${t}.cc)
      target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    else()
      add_executable(fuzz_${t} ${FUZZ_DIR}/fuzz_${t}.cc ${FUZZ_DIR}/replay_main.cc)
      add_test(NAME fuzz.replay.${t} COMMAND fuzz_${t} ${FUZZ_DIR}/corpus/${t})
    endif()
  endforeach()
  target_link_libraries(fuzz_scene PRIVATE granlab_dem)
  target_link_libraries(fuzz_request PRIVATE granlab_server_lib)
endif()

# Deployment files (deploy/): offline checks of the systemd units and the
# Kubernetes manifests (label deploy; each skips, as ctest "Skipped", when its
# tool is missing), and the real single-node Slurm test (label slurm: needs
# root and the Slurm packages; excluded from `setup.sh test`, run by
# `setup.sh test-slurm`).
if(TARGET granlab-worker AND TARGET granlab-server)
  add_test(NAME systemd_units COMMAND ${PROJECT_SOURCE_DIR}/deploy/systemd/test-units.sh $<TARGET_FILE_DIR:granlab-worker>)
  add_test(NAME k8s_manifests COMMAND ${PROJECT_SOURCE_DIR}/deploy/k8s/test-manifests.sh ${CMAKE_BINARY_DIR}/k8s-validate)
  set_tests_properties(systemd_units k8s_manifests PROPERTIES LABELS deploy SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
if(TARGET granlab-worker AND TARGET granlab-server AND TARGET granlab)
  add_test(NAME slurm_array COMMAND ${PROJECT_SOURCE_DIR}/deploy/slurm/test-slurm.sh $<TARGET_FILE_DIR:granlab-worker>)
  set_tests_properties(slurm_array PROPERTIES LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 600 RUN_SERIAL ON)
endif()

# The whole loading protocol side by side with LAMMPS:
# dem/bench/lammps/protocol.py in its CI form, mu = 0.3 non-rotating, the
# first loading branch (121 states, ~30 s on 2 cores: granlab and lmp run
# pipelined). Label lammps; skipped (77) without /usr/bin/lmp.
if(TARGET granlab-worker)
  add_test(NAME lammps_protocol
           COMMAND ${PROJECT_SOURCE_DIR}/dem/bench/lammps/protocol.py --first-loading-only --skip-without-lammps
                   --worker $<TARGET_FILE:granlab-worker>)
  set_tests_properties(lammps_protocol PROPERTIES LABELS lammps SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()

# The physics version (common/physics_key.cmake): the build's key is the
# tree's, and only edits that can change results change it.
add_test(NAME physics_key
         COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} "-DFLAGS=${GRANLAB_PHYSICS_FLAGS}"
                 -DVERSION_CC=${CMAKE_BINARY_DIR}/common/version.cc -DWORK=${CMAKE_CURRENT_BINARY_DIR}/physics_key
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/common/physics_key_test.cmake)
