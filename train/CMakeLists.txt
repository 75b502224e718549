# The trainer. posefree_rl holds the torch-free reinforcement-learning maths (returns, V-trace,
# the priority replay) so that it compiles and tests in seconds; posefree_train holds everything
# that includes LibTorch (about 30 s and 1 GB of compiler memory per file: keep them few).
add_library(posefree_rl
  archive_integrity.cpp
  config.cpp
  data_split.cpp
  local_ranks.cpp
  metrics_log.cpp
  returns.cpp
  replay.cpp
  teacher.cpp
)
target_include_directories(posefree_rl PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/posefree>)
target_link_libraries(posefree_rl PUBLIC posefree_envs nlohmann_json::nlohmann_json
                      PRIVATE tomlplusplus::tomlplusplus ZLIB::ZLIB)

add_library(posefree_train
  policy.cpp
  losses.cpp
  rollout.cpp
  rollout_store.cpp
  ppo_update.cpp
  vtrace_update.cpp
  imitation_update.cpp
  checkpoint.cpp
  greedy.cpp
  distributed.cpp
  learner.cpp
  weight_average.cpp
  trainer.cpp
  rank_group.cpp
)
target_include_directories(posefree_train PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/posefree> ${GLOO_INCLUDE_DIR})
target_link_libraries(posefree_train PUBLIC posefree_rl posefree_envs PRIVATE ${TORCH_LIBRARIES}
                      nlohmann_json::nlohmann_json)
