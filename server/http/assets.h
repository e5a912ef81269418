// Files embedded into the binary at build time (server/http/embed_assets.cmake):
// the pages' scripts and style from server/http/assets/ and Chart.js from
// Debian's libjs-chart.js, so the dashboard works with no network at all.
#pragma once

#include <string_view>

namespace granlab::server::http {

struct Asset {
  std::string_view name, mime, data;
};

// The asset called `name` (a file name, e.g. "chart.min.js"), or nullptr.
const Asset* find_asset(std::string_view name);

}  // namespace granlab::server::http
