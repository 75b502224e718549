// What `posefree bench render` reports of its rows (tools/render_bench_report.cpp): the table,
// the mixed-batch summary, and the PNG charts.
#pragma once

#include <filesystem>
#include <vector>

#include "tools/render_bench.h"

namespace posefree::cli::render_bench {

// Every row, one a line: backend, object, mesh, batch, size, triangles, rate, CPU time,
// fidelity and device memory.
void print_table(const std::vector<Row>& rows);

// A mixed row against the same hypotheses rendered as one-mesh batches of the same size: those
// take the mean of 1 / rate over the meshes per hypothesis (round-robin: equal shares), so
// their rate is the harmonic mean of the one-mesh rows, and their CPU time per hypothesis the
// mean of the rows' (steadier than the rate on a shared machine).
void print_mixed_summary(const std::vector<Row>& rows);

// The charts below go into the folder `out`; `batches` is the --batch list the rows ran.

// Hypotheses/s against triangles per hypothesis, one chart per resolution: a point per one-mesh
// row set (every --mesh, full and LOD), a line per backend, at the batch nearest 256 (the CPU
// reference at its own batch, the conventional path at 1). Several meshes give several points.
void write_triangle_charts(const std::filesystem::path& out, const std::vector<int>& batches,
                           const std::vector<Row>& rows, const std::vector<int>& resolutions);

// Hypotheses/s against the batch size, one chart per resolution.
void write_batch_charts(const std::filesystem::path& out, const std::vector<int>& batches,
                        const std::vector<Row>& rows, const std::vector<int>& resolutions);

}  // namespace posefree::cli::render_bench
