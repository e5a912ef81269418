#include "plain_json.h"

#include <google/protobuf/util/json_util.h>

#include <charconv>
#include <set>
#include <string>

namespace granlab::v1 {
namespace {

void unquote(nlohmann::json& x) {
  static const std::set<std::string> kInt64 = {"id", "sweep_id", "seed", "states_done", "first_seed"};
  static const std::set<std::string> kEmbedded = {"scene_json", "base_scene_json"};
  if (!x.is_object()) return;
  for (auto it = x.begin(); it != x.end(); ++it) {
    if (kInt64.count(it.key()) && it->is_string()) {
      const std::string& s = it->get_ref<const std::string&>();
      std::int64_t v = 0;
      const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (ec == std::errc() && end == s.data() + s.size() && !s.empty()) *it = v;
    } else if (kEmbedded.count(it.key()) && it->is_string()) {
      nlohmann::json inner = nlohmann::json::parse(it->get_ref<const std::string&>(), nullptr, false);
      if (!inner.is_discarded()) *it = std::move(inner);
    } else if (it->is_object()) {
      unquote(*it);
    }
  }
}

}  // namespace

nlohmann::json plain_json(const google::protobuf::Message& m) {
  std::string s;
  google::protobuf::util::JsonPrintOptions o;
  o.always_print_primitive_fields = true;
  o.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(m, &s, o);
  nlohmann::json j = nlohmann::json::parse(s, nullptr, false);
  unquote(j);
  return j;
}

}  // namespace granlab::v1
