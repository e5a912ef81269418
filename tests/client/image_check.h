// Checks on rendered images for tests: a PNG's size from its IHDR chunk and
// the number of data series in a gnuplot SVG (one <g id="gnuplot_plot_N"> each).
#pragma once

#include <cstdint>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <utility>

namespace granlab::plot {

inline std::optional<std::pair<int, int>> png_size(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  unsigned char h[24];
  if (!in.read(reinterpret_cast<char*>(h), sizeof h)) return std::nullopt;
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  for (int i = 0; i < 8; ++i)
    if (h[i] != kSig[i]) return std::nullopt;
  if (std::string(reinterpret_cast<char*>(h + 12), 4) != "IHDR") return std::nullopt;
  auto be32 = [&](int o) { return int(uint32_t(h[o]) << 24 | uint32_t(h[o + 1]) << 16 | uint32_t(h[o + 2]) << 8 | h[o + 3]); };
  return std::make_pair(be32(16), be32(20));
}

inline int svg_series_count(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  if (s.find("<svg") == std::string::npos || s.find("</svg>") == std::string::npos) return -1;
  int n = 0;
  for (std::size_t p = 0; (p = s.find("id=\"gnuplot_plot_", p)) != std::string::npos; ++p) ++n;
  return n;
}

}  // namespace granlab::plot
