# The physics version: a key over what determines a job's numbers, so that
# results and leases survive commits that change none of them (docs, client,
# server, tests) and follow every commit that changes any (docs/architecture.md,
# "Physics versions"). What it covers:
#   - every source of the DEM library, dem/ (physics, protocol, measurement,
#     fits, the row writers: *.h, *.cc, *.inc) and its CMakeLists.txt (which
#     sets per-file flags), but not dem/bench/;
#   - the compiler and its version, the flags the library is compiled with
#     (FLAGS, passed by common/CMakeLists.txt), and the versions of the
#     header libraries compiled into it (Eigen, nlohmann/json).
# Usable in script mode: cmake -DSRC=<tree> -DFLAGS=<text> -P physics_key.cmake
# prints "physics_key=<key>"; version.cmake includes it and uses the function.
function(granlab_physics_key src flags out_var)
  # Sources and build rules only: an editor's backup or a note is not physics.
  file(GLOB_RECURSE files RELATIVE ${src}/dem ${src}/dem/*.h ${src}/dem/*.cc ${src}/dem/*.inc
       ${src}/dem/CMakeLists.txt)
  list(FILTER files EXCLUDE REGEX "^bench/")
  list(SORT files)
  set(manifest "granlab physics key v1\nflags ${flags}\n")
  foreach(f IN LISTS files)
    file(SHA256 ${src}/dem/${f} h)
    string(APPEND manifest "${h}  dem/${f}\n")
  endforeach()
  string(SHA256 key "${manifest}")
  string(SUBSTRING ${key} 0 16 key)
  set(${out_var} "p${key}" PARENT_SCOPE)
endfunction()

if(CMAKE_SCRIPT_MODE_FILE STREQUAL CMAKE_CURRENT_LIST_FILE)
  if(NOT SRC)
    message(FATAL_ERROR "physics_key.cmake: pass -DSRC=<source tree> (and -DFLAGS=<compiler and flags>)")
  endif()
  granlab_physics_key(${SRC} "${FLAGS}" key)
  message("physics_key=${key}")
endif()
