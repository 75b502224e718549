// Line charts as PNG or SVG, drawn by PLplot (tools/plot.cpp): labelled axes, log scales and a
// legend, for the benchmark, evaluation and training-curve figures.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace posefree::plot {

struct Series {
  std::string label;
  std::vector<double> x, y;
};

struct LineChart {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  std::vector<Series> series;
  int width = 900, height = 560;
};

// Writes `chart` to `path` (.png or .svg by extension). Throws std::runtime_error on failure.
void write_chart(const LineChart& chart, const std::filesystem::path& path);

}  // namespace posefree::plot
