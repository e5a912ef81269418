# gRPC/protobuf codegen for granlab.v1 (module-mode FindProtobuf, APPEND_PATH
# for flat output).
add_library(granlab_proto STATIC granlab/v1/granlab.proto plain_json.cc status_names.cc)
target_link_libraries(granlab_proto PUBLIC protobuf::libprotobuf gRPC::grpc++ nlohmann_json::nlohmann_json)
target_include_directories(granlab_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET granlab_proto LANGUAGE cpp APPEND_PATH)
protobuf_generate(TARGET granlab_proto LANGUAGE grpc APPEND_PATH
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>")
# Generated code is not ours to keep warning-free.
target_compile_options(granlab_proto PRIVATE -w)
