// User-supplied text (sweep names, worker hosts, error texts, release
// reasons, request paths) as it may appear in the server log: control
// characters escaped, so that a name cannot forge log lines or move the
// terminal's cursor, and the length bounded.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace granlab::server {

// Bytes below 0x20, 0x7f and the backslash become \n, \t, \r, \\ or \xNN;
// everything else (UTF-8 included) is kept. Past `max_bytes` of input the
// rest is replaced by "...(+N bytes)".
std::string log_text(std::string_view s, std::size_t max_bytes = 200);

}  // namespace granlab::server
