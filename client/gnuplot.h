// Figures rendered by gnuplot (the lab's plotting tool), shared by
// `granlab plot` and `granlab study`. A Figure is data plus a few settings;
// render() writes one self-contained script (data inline as datablocks, so
// `gnuplot NAME.gp` reproduces or restyles the picture by hand) and runs
// gnuplot once per output format.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "common/status.h"

namespace granlab::plot {

struct Series {
  std::string title;                       // legend entry ("" = notitle)
  std::string style = "linespoints";       // gnuplot `with` clause, e.g. "points pt 7", "yerrorbars"
  std::string using_cols = "1:2";          // gnuplot `using` clause over the rows' columns
  std::vector<std::vector<double>> rows;   // one row per data point; NaN is written as NaN (a gap)
};

struct Figure {
  std::string title, xlabel, ylabel;
  bool logx = false, logy = false;
  int width = 900, height = 650;           // pixels (PNG) and SVG canvas
  std::vector<std::string> preamble;       // extra gnuplot commands before `plot` (ranges, keys, objects)
  std::vector<Series> series;
};

// The script for `fig`, without terminal and output (render() adds them).
std::string script(const Figure& fig);

enum class Format { kPng, kSvg };

// Writes `<base>.gp` and renders `<base>.png` and/or `<base>.svg`. An error
// names gnuplot's complaint, or how to install gnuplot if it is missing.
Status render(const Figure& fig, const std::filesystem::path& base,
              const std::vector<Format>& formats = {Format::kPng, Format::kSvg});

// Runs `gnuplot -e PRELUDE` on a copy of `script_text` in a private (0700)
// temporary directory, removed afterwards; exposed for figures that need a
// hand-written script (e.g. several panels).
Status run_gnuplot(const std::string& prelude, const std::string& script_text);

}  // namespace granlab::plot
