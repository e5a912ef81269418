#include "server/log_text.h"

#include <cstdio>

namespace granlab::server {

std::string log_text(std::string_view s, std::size_t max_bytes) {
  const std::size_t n = s.size() < max_bytes ? s.size() : max_bytes;
  std::string out;
  out.reserve(n + 16);
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    switch (c) {
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      case '\\': out += "\\\\"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[5];
          std::snprintf(buf, sizeof buf, "\\x%02x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  if (n < s.size()) out += "...(+" + std::to_string(s.size() - n) + " bytes)";
  return out;
}

}  // namespace granlab::server
