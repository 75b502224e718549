// Subcommands of the `posefree` executable; each registers its options and its run function.
#pragma once

#include <CLI/CLI.hpp>

namespace posefree::cli {

void add_render_command(CLI::App& app);
void add_bench_render_command(CLI::App& bench);
void add_bench_env_command(CLI::App& bench);
void add_synth_command(CLI::App& app);
void add_refine_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_train_command(CLI::App& app);
void add_bench_train_command(CLI::App& bench);
void add_viz_command(CLI::App& app);

// Default mesh of commands that have a built-in example (shipped in assets/).
std::string default_mesh_path();

}  // namespace posefree::cli
