# What the service and the DEM library share, and nothing of either: status
# and results, job states, addresses, CSV fields, the remaining-time
# estimate, the code version. No Eigen, no OpenSSL, no gRPC, no SQLite.
set(GRANLAB_VERSION_CC ${CMAKE_CURRENT_BINARY_DIR}/version.cc)
# What the physics version covers besides dem/'s sources: the compiler, the
# flags every file of the library gets (dem/CMakeLists.txt's per-file ones
# are in its hashed text), and the header libraries compiled into it.
string(TOUPPER "${CMAKE_BUILD_TYPE}" _bt)
get_directory_property(_opts COMPILE_OPTIONS)
string(REPLACE ";" " " _opts "${_opts}")
set(GRANLAB_PHYSICS_FLAGS "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} ${CMAKE_SYSTEM_PROCESSOR} \
${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_bt}} ${_opts} -std=c++${CMAKE_CXX_STANDARD} \
Eigen ${Eigen3_VERSION} nlohmann_json ${nlohmann_json_VERSION}")
string(REGEX REPLACE "  +" " " GRANLAB_PHYSICS_FLAGS "${GRANLAB_PHYSICS_FLAGS}")
string(STRIP "${GRANLAB_PHYSICS_FLAGS}" GRANLAB_PHYSICS_FLAGS)
set(GRANLAB_PHYSICS_FLAGS "${GRANLAB_PHYSICS_FLAGS}" PARENT_SCOPE)  # for the key's test
add_custom_target(granlab_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/version.cc.in
          -DOUT=${GRANLAB_VERSION_CC} -DPROJECT_VERSION=${PROJECT_VERSION} "-DFLAGS=${GRANLAB_PHYSICS_FLAGS}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake
  BYPRODUCTS ${GRANLAB_VERSION_CC}
  VERBATIM
  COMMENT "Code and physics versions (git describe, physics_key.cmake)")
add_library(granlab_common STATIC status.cc job_state.cc address.cc remaining_time.cc ${GRANLAB_VERSION_CC})
add_dependencies(granlab_common granlab_version)
target_include_directories(granlab_common PUBLIC ${PROJECT_SOURCE_DIR})
