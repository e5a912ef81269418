// A guard for JSON text from outside, run before nlohmann sees it: its DOM
// costs tens of bytes per level of nesting, so a few MB of '[' would take
// seconds and gigabytes. The one nesting check for the scene parser and the
// server's row parser (each sets its own limit and words its own message).
#pragma once

#include <cstddef>
#include <string_view>

namespace granlab {

// The offset of the first '[' or '{' outside a string that opens nesting
// level max_depth + 1; std::string_view::npos when the text nests at most
// max_depth levels.
std::size_t json_too_deep_at(std::string_view text, int max_depth);

}  // namespace granlab
