# What the service and the DEM library share, and nothing of either: status
# and results, job states, addresses, CSV fields, the remaining-time
# estimate, the code version. No Eigen, no OpenSSL, no gRPC, no SQLite.
set(GRANLAB_VERSION_CC ${CMAKE_CURRENT_BINARY_DIR}/version.cc)
add_custom_target(granlab_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/version.cc.in
          -DOUT=${GRANLAB_VERSION_CC} -DPROJECT_VERSION=${PROJECT_VERSION} -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake
  BYPRODUCTS ${GRANLAB_VERSION_CC}
  COMMENT "Code version (git describe)")
add_library(granlab_common STATIC status.cc job_state.cc address.cc remaining_time.cc ${GRANLAB_VERSION_CC})
add_dependencies(granlab_common granlab_version)
target_include_directories(granlab_common PUBLIC ${PROJECT_SOURCE_DIR})
