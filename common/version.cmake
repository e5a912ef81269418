# Writes the code version stored with every result (git describe of the
# source tree) and the physics version (physics_key.cmake) into version.cc at
# every build, not only at configure time: results computed after a commit
# must not carry the version of the commit the build directory was configured
# at. The file is rewritten only when a version changed, so an unchanged tree
# rebuilds nothing.
include(${CMAKE_CURRENT_LIST_DIR}/physics_key.cmake)
execute_process(COMMAND git describe --always --dirty --abbrev=12
  WORKING_DIRECTORY ${SRC} OUTPUT_VARIABLE GRANLAB_GIT
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT GRANLAB_GIT)
  set(GRANLAB_GIT "unknown")
endif()
granlab_physics_key(${SRC} "${FLAGS}" GRANLAB_PHYSICS)
configure_file(${IN} ${OUT}.tmp @ONLY)
file(COPY_FILE ${OUT}.tmp ${OUT} ONLY_IF_DIFFERENT)
file(REMOVE ${OUT}.tmp)
