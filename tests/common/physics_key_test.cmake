# The physics version follows what determines the numbers and nothing else
# (common/physics_key.cmake): run as
#   cmake -DSRC=<tree> -DFLAGS=<the build's> -DVERSION_CC=<build>/common/version.cc -DWORK=<dir> -P this
# 1. The key of the real tree with the build's flags is the build's key.
# 2. On a copy of the tree: a README, a docs, a client/server/test edit and a
#    benchmark or Markdown file under dem/ keep the key; an edit of any dem/
#    source (a comment too: the key is over text, on purpose), a new dem/
#    file, or other flags change it.
include(${CMAKE_CURRENT_LIST_DIR}/../../common/physics_key.cmake)

function(expect what a b op)
  if(op STREQUAL "same" AND NOT a STREQUAL b)
    message(FATAL_ERROR "${what}: the key changed (${a} -> ${b}) but no result can")
  elseif(op STREQUAL "differ" AND a STREQUAL b)
    message(FATAL_ERROR "${what}: the key stayed ${a} but results may change")
  endif()
  message(STATUS "ok: ${what}: ${op} (${a} ${b})")
endfunction()

granlab_physics_key(${SRC} "${FLAGS}" real)
file(READ ${VERSION_CC} cc)
string(REGEX MATCH "kPhysicsVersion = \"([^\"]*)\"" _ "${cc}")
expect("this tree with the build's flags against the build's kPhysicsVersion" "${CMAKE_MATCH_1}" "${real}" same)

set(t ${WORK}/tree)
file(REMOVE_RECURSE ${t})
file(MAKE_DIRECTORY ${t}/docs ${t}/server ${t}/tests)
file(COPY ${SRC}/dem DESTINATION ${t})
file(WRITE ${t}/README.md "granlab\n")
file(WRITE ${t}/docs/physics.md "physics\n")
file(WRITE ${t}/server/store.cc "// store\n")
granlab_physics_key(${t} "${FLAGS}" base)
expect("a copy of dem/ against the tree" "${real}" "${base}" same)

macro(edit what file text op)
  file(APPEND ${t}/${file} "${text}")
  granlab_physics_key(${t} "${FLAGS}" now)
  expect("${what}" "${base}" "${now}" ${op})
  set(base ${now})
endmacro()
edit("README-only edit" README.md "more words\n" same)
edit("docs edit" docs/physics.md "a figure\n" same)
edit("server edit" server/store.cc "// a new index\n" same)
edit("a benchmark under dem/bench" dem/bench/granlab_bench.cc "// faster\n" same)
edit("an editor backup under dem/" dem/fire.cc~ "x\n" same)
edit("a Markdown note under dem/" dem/NOTES.md "why\n" same)
edit("a comment in the force kernel" dem/contact_kernel.h "// why\n" differ)
edit("the protocol" dem/protocol.cc "static int unused_for_the_test = 0;\n" differ)
edit("a new source in dem/" dem/new_law.h "#pragma once\n" differ)
edit("the library's CMake (per-file flags)" dem/CMakeLists.txt "# -march\n" differ)
granlab_physics_key(${t} "${FLAGS} -ffast-math" fast)
expect("other compiler flags" "${base}" "${fast}" differ)
file(REMOVE_RECURSE ${t})
