// The one π of the code base, the core's and the tests'.
#pragma once

#include <numbers>

namespace granlab {

inline constexpr double kPi = std::numbers::pi;  // the same double as 3.14159265358979323846 and M_PI

}  // namespace granlab
