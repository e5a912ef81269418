// libFuzzer target: the scene JSON parser (dem/scene.cc).
// Properties: never a crash or sanitizer report; a rejection is always
// kInvalidArgument with a short message; an accepted scene's canonical text
// parses again to the same hash.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "dem/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto r = granlab::Scene::parse(text);
  if (!r.ok()) {
    if (r.status().code() != granlab::StatusCode::kInvalidArgument || r.status().message().empty() ||
        r.status().message().size() > 4096) {
      std::fprintf(stderr, "bad rejection: %s\n", r.status().ToString().c_str());
      std::abort();
    }
    return 0;
  }
  const std::string canon = r->canonical();
  auto again = granlab::Scene::parse(canon);
  if (!again.ok() || again->hash() != r->hash()) {
    std::fprintf(stderr, "canonical form does not round-trip: %s\n", canon.c_str());
    std::abort();
  }
  return 0;
}
