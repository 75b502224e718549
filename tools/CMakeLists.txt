add_executable(posefree
  main.cpp
  plot.cpp
  poses_file.cpp
  cmd_render.cpp
  cmd_bench_render.cpp
  render_bench.cpp
  render_bench_report.cpp
  cmd_bench_env.cpp
  cmd_synth.cpp
  cmd_refine.cpp
  refine_inputs.cpp
  refine_parts.cpp
  refine_batches.cpp
  refine_summary.cpp
  cmd_eval.cpp
  cmd_train.cpp
  cmd_bench_train.cpp
  train_options.cpp
  shipped_assets.cpp
  rank_launch.cpp
  overlay.cpp
  cmd_viz.cpp
)
target_compile_definitions(posefree PRIVATE POSEFREE_ASSETS_DIR="${CMAKE_SOURCE_DIR}/assets")
target_link_libraries(posefree PRIVATE posefree_train posefree_envs posefree_engine nlohmann_json::nlohmann_json CLI11::CLI11 PNG::PNG
                      PkgConfig::PLPLOT)
