// The one π of the code base. Include it from .cc files only: a header that
// pulled it in would clash with a file's own local kPi while such remain.
#pragma once

#include <numbers>

namespace granlab {

inline constexpr double kPi = std::numbers::pi;  // the same double as 3.14159265358979323846 and M_PI

}  // namespace granlab
