// What `posefree bench render` reports of its rows (tools/render_bench_report.h): the table,
// the mixed-batch summary, and the charts against the batch size and against mesh size.
#include "tools/render_bench_report.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "tools/plot.h"

namespace posefree::cli::render_bench {

void print_table(const std::vector<Row>& rows) {
  fmt::print("\n{:<13} {:<12} {:<5} {:>6} {:>9} {:>10} {:>14} {:>11} {:>9} {:>11}\n", "backend", "object",
             "mesh", "batch", "size", "triangles", "hypotheses/s", "CPU us/hyp", "fidelity", "memory MiB");
  for (const Row& r : rows)
    fmt::print("{:<13} {:<12} {:<5} {:>6} {:>9} {:>10} {:>14.0f} {:>11.1f} {:>9.4f} {:>11.1f}\n", r.backend,
               r.object, r.mesh_kind, r.batch, fmt::format("{}x{}", r.width, r.height), r.triangles,
               r.hypotheses_per_s, r.cpu_us_per_hypothesis, r.fidelity_iou, r.device_memory_bytes / 1048576.0);
}

void print_mixed_summary(const std::vector<Row>& rows) {
  bool header = false;
  for (const Row& mixed : rows) {
    if (mixed.object != "mixed") continue;
    double inverse_sum = 0, cpu_us_sum = 0;
    std::string parts;
    int meshes = 0;
    for (const Row& r : rows)
      if (r.object != "mixed" && r.backend == mixed.backend && r.mesh_kind == mixed.mesh_kind &&
          r.batch == mixed.batch && r.width == mixed.width && r.height == mixed.height &&
          r.hypotheses_per_s > 0) {
        inverse_sum += 1.0 / r.hypotheses_per_s;
        cpu_us_sum += r.cpu_us_per_hypothesis;
        parts += fmt::format("{}{} {:.0f}", meshes++ ? ", " : "", r.object, r.hypotheses_per_s);
      }
    if (meshes == 0) continue;
    if (!header)
      fmt::print("\nMixed batches (round-robin over the meshes, one submission) vs the same "
                 "hypotheses as one-mesh batches:\n");
    header = true;
    const double separate = meshes / inverse_sum, separate_cpu_us = cpu_us_sum / meshes;
    fmt::print("  {:<12} {:<4} {:>4}x{:<4} batch {:>5}: mixed {:>7.0f}/s, one-mesh {:>7.0f}/s "
               "(harmonic mean of {}): {:.2f}x; CPU us/hyp mixed {:.0f}, one-mesh {:.0f}\n",
               mixed.backend, mixed.mesh_kind, mixed.width, mixed.height, mixed.batch,
               mixed.hypotheses_per_s, separate, parts, mixed.hypotheses_per_s / separate,
               mixed.cpu_us_per_hypothesis, separate_cpu_us);
  }
}

void write_triangle_charts(const std::filesystem::path& out, const std::vector<int>& batches,
                           const std::vector<Row>& rows, const std::vector<int>& resolutions) {
  int batch = batches.front();
  for (const int b : batches)
    if (std::abs(b - 256) < std::abs(batch - 256)) batch = b;
  for (int res : resolutions) {
    plot::LineChart chart{
        fmt::format("Throughput against mesh size at {}x{}, {} per submission", res, res, batch),
        "triangles per hypothesis", "hypotheses / s", true, true, {}};
    for (const std::string& backend : kBackends) {
      std::vector<std::pair<double, double>> points;
      for (const Row& r : rows) {
        const bool batched = !is_cpu_backend(r.backend) && r.backend != "conventional";
        if (r.width == res && r.backend == backend && r.object != "mixed" && r.hypotheses_per_s > 0 &&
            (!batched || r.batch == batch))
          points.emplace_back(double(r.triangles), r.hypotheses_per_s);
      }
      if (points.size() < 2) continue;  // a line needs two meshes (a full mesh and its LOD)
      std::sort(points.begin(), points.end());
      plot::Series s{backend, {}, {}};
      for (const auto& [x, y] : points) s.x.push_back(x), s.y.push_back(y);
      chart.series.push_back(std::move(s));
    }
    if (chart.series.empty()) continue;
    const auto path = out / fmt::format("bench_render_triangles_{}px.png", res);
    plot::write_chart(chart, path);
    spdlog::info("chart: {}", path.string());
  }
}

void write_batch_charts(const std::filesystem::path& out, const std::vector<int>& batches,
                        const std::vector<Row>& rows, const std::vector<int>& resolutions) {
  for (int res : resolutions) {
    plot::LineChart chart{fmt::format("Mask + IoU + centroid throughput at {}x{}", res, res),
                          "hypotheses per submission", "hypotheses / s", true, true, {}};
    // The first mesh and the mix: a line per backend and mesh of every mesh would be more lines
    // than a chart can tell apart (write_triangle_charts has a point for each mesh).
    std::vector<std::string> objects;
    for (const Row& r : rows)
      if (std::find(objects.begin(), objects.end(), r.object) == objects.end() &&
          (objects.empty() || r.object == "mixed"))
        objects.push_back(r.object);
    auto series_for = [&](const std::string& backend, const std::string& kind, const std::string& object) {
      plot::Series s{objects.size() > 1 ? fmt::format("{} ({}, {})", backend, kind, object)
                                        : fmt::format("{} ({})", backend, kind),
                     {}, {}};
      for (const Row& r : rows)
        if (r.width == res && r.backend == backend && r.mesh_kind == kind && r.object == object) {
          s.x.push_back(r.batch);
          s.y.push_back(r.hypotheses_per_s);
        }
      // Single-point backends are drawn flat across the batch axis for comparison.
      if (s.x.size() == 1) {
        const double y = s.y[0];
        s.x = {double(batches.front()), double(batches.back())};
        s.y = {y, y};
      }
      if (!s.x.empty()) chart.series.push_back(std::move(s));
    };
    for (const std::string& backend : kBackends)
      for (const char* kind : {"lod", "full"})
        for (const std::string& object : objects) series_for(backend, kind, object);
    if (chart.series.empty()) continue;
    const auto path = out / fmt::format("bench_render_{}px.png", res);
    plot::write_chart(chart, path);
    spdlog::info("chart: {}", path.string());
  }
}

}  // namespace posefree::cli::render_bench
