// posefree: 6D pose refinement with reinforcement learning from 2D masks.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <exception>

#include "tools/commands.h"
#include "tools/shipped_assets.h"

namespace posefree::cli {

std::string default_mesh_path() { return (assets_dir() / "toy_figure.ply").string(); }

}  // namespace posefree::cli

// Exit status (README): 0 success, 1 a runtime error (bad input file, device error), 2 a usage
// error (the command line). Log lines, warnings and errors go to stderr; results that a command
// prints (tables, figures) go to stdout, so they can be piped.
int main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_mt("posefree"));
  CLI::App app{
      "posefree: batched Vulkan rendering and reinforcement-learning pose refinement from masks.\n"
      "Poses are object-to-camera (R, t in mm), OpenCV camera, BOP file conventions."};
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Debug logging");
  posefree::cli::add_render_command(app);
  posefree::cli::add_synth_command(app);
  posefree::cli::add_refine_command(app);
  posefree::cli::add_eval_command(app);
  posefree::cli::add_train_command(app);
  posefree::cli::add_viz_command(app);
  auto* bench = app.add_subcommand("bench", "Benchmarks that print figures (tables, JSON, charts)");
  bench->require_subcommand(1);
  posefree::cli::add_bench_render_command(*bench);
  posefree::cli::add_bench_env_command(*bench);
  posefree::cli::add_bench_train_command(*bench);
  app.parse_complete_callback([&] {
    spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version are successes
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
