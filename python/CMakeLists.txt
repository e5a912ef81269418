# The Python client (package `granlab`, python/granlab): its gRPC stubs are
# generated from proto/granlab/v1/granlab.proto with protoc and
# grpc_python_plugin (Debian protobuf-compiler-grpc) into the build tree,
# next to a copy of the package sources, so that BUILD/python is importable:
#   PYTHONPATH=BUILD/python /usr/bin/python3 -c "import granlab"
# Generated code is never checked in. Tests: python/tests (pytest, Debian's
# /usr/bin/python3), ctest label `python`.
find_program(GRANLAB_GRPC_PYTHON_PLUGIN grpc_python_plugin)
set(GRANLAB_PYTHON /usr/bin/python3 CACHE FILEPATH
    "Python for the client's tests: Debian's, with python3-grpcio, -protobuf, -pandas, -pytest")
if(NOT GRANLAB_GRPC_PYTHON_PLUGIN)
  message(STATUS "granlab python client: grpc_python_plugin not found (protobuf-compiler-grpc): not built")
  return()
endif()

set(PY_OUT ${CMAKE_CURRENT_BINARY_DIR})
set(PY_PROTO ${PROJECT_SOURCE_DIR}/proto/granlab/v1/granlab.proto)
set(PY_STUBS ${PY_OUT}/granlab/v1/granlab_pb2.py ${PY_OUT}/granlab/v1/granlab_pb2_grpc.py)
add_custom_command(OUTPUT ${PY_STUBS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PY_OUT}/granlab/v1
  COMMAND protobuf::protoc -I ${PROJECT_SOURCE_DIR}/proto --python_out=${PY_OUT} --grpc_python_out=${PY_OUT}
          --plugin=protoc-gen-grpc_python=${GRANLAB_GRPC_PYTHON_PLUGIN} ${PY_PROTO}
  DEPENDS ${PY_PROTO}
  COMMENT "Generating the Python gRPC stubs of granlab.v1"
  VERBATIM)

file(GLOB_RECURSE PY_SOURCES CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} granlab/*.py)
set(PY_COPIES)
foreach(f ${PY_SOURCES})
  add_custom_command(OUTPUT ${PY_OUT}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${PY_OUT}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f} VERBATIM)
  list(APPEND PY_COPIES ${PY_OUT}/${f})
endforeach()
add_custom_target(granlab_python ALL DEPENDS ${PY_STUBS} ${PY_COPIES})

# granlab-programme (python/granlab/programme): a launcher next to the other
# executables that runs the package of this build tree with Debian's Python.
file(RELATIVE_PATH PY_FROM_BIN ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${PY_OUT})
file(GENERATE OUTPUT ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/granlab-programme
  CONTENT "#!/bin/sh\n# Runs granlab.programme from this build tree (python/granlab/programme/__main__.py).\nhere=$(dirname \"$(readlink -f \"$0\")\")\nPYTHONPATH=\"$here/${PY_FROM_BIN}\${PYTHONPATH:+:$PYTHONPATH}\" exec ${GRANLAB_PYTHON} -m granlab.programme \"$@\"\n"
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)

if(TARGET granlab-server AND TARGET granlab-worker AND TARGET granlab)
  add_dependencies(granlab_python granlab-server granlab-worker granlab)
  # One pytest session: a real granlab-server with a local pool of real
  # workers on loopback (python/tests/conftest.py), tiny scenes.
  add_test(NAME python.client
           COMMAND ${GRANLAB_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python.client PROPERTIES LABELS python TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PY_OUT};PYTHONDONTWRITEBYTECODE=1;GRANLAB_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};GRANLAB_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
