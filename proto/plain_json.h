// A message as the CLI and the dashboard print it: proto field names, every
// field (defaults included), int64 ids as numbers rather than the proto3
// mapping's strings, and the embedded JSON strings (scene_json,
// base_scene_json) as objects.
#pragma once

#include <google/protobuf/message.h>

#include <nlohmann/json.hpp>

namespace granlab::v1 {

nlohmann::json plain_json(const google::protobuf::Message& m);

}  // namespace granlab::v1
