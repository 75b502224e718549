# The environment side: BOP data, pose actions, rewards. Knows the engine, not LibTorch.
add_library(posefree_envs
  annotation_split.cpp
  bop_dataset.cpp
  bop_json.cpp
  bop_models.cpp
  bop_results.cpp
  bop_targets.cpp
  bop_writer.cpp
  coco_rle.cpp
  detections.cpp
  detection_targets.cpp
  episode_source.cpp
  evaluation.cpp
  batch_env.cpp
  image_cache.cpp
  instance_masks.cpp
  vsd.cpp
  mask_scorer.cpp
  object_meshes.cpp
  observation.cpp
  pose_metrics.cpp
  pose_noise.cpp
  pose_update.cpp
  reward.cpp
  search_refiner.cpp
  synth.cpp
  synth_config.cpp
  synth_paint.cpp
  synth_scene.cpp
  zoom.cpp
)
target_include_directories(posefree_envs PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/posefree>)
target_link_libraries(posefree_envs PUBLIC posefree_engine PRIVATE nlohmann_json::nlohmann_json)
