// Synthetic training data in the BOP format, for objects that have no real images and for the
// built-in demo: one mesh rendered at random poses over random backgrounds.
//
// Layout written under SynthConfig::out (readable by BopDataset::open({out, "train"})):
//   camera.json                                   image size, intrinsics, depth_scale 1
//   models/obj_XXXXXX.ply, models/models_info.json  the mesh (a copy) and its diameter and bounds
//   train/000001/rgb/%06d.png                      the object composited over its background
//   train/000001/mask_visib/%06d_000000.png        its visible silhouette, 0/255
//   train/000001/scene_gt.json, scene_camera.json, scene_gt_info.json
// Image ids run from 0. No depth images are written (scene_camera's depth_scale is 1 regardless).
//
// Poses: rotation uniform on SO(3); the depth of the model's bounding-box centre uniform in
// [min_distance_mm, max_distance_mm]; its projection uniform over the image less a margin of
// centre_margin times the object's projected radius, so the object is mostly in view but may
// be cut by the border. A draw is repeated while the model's box is not wholly in front of the
// near plane and inside the padded raster below.
//
// Backgrounds (random_background): a bilinear blend of four random corner colours, overlaid
// with 20-60 random ellipses from 1% to 35% of the image across (log-uniform, so many are at the
// scale of the object's parts); each has a smooth colour ramp or, one in three, stripes 3-30 px
// apart, and a hard or soft (up to 4 px) edge. Then uniform per-pixel noise goes over the whole
// composite, object included. So none of colour, smoothness, fine detail, edge sharpness or
// noise level tells object from background; shape and shading do, which is what a pose method
// should use. About 7 ms for 640x480 on one core of this project's machine.
//
// Visibility: there is no occluder, so the only hidden part of the silhouette is what falls
// outside the image. Each pose is also rendered into a raster padded by half the image size on
// every side at the same pixel scale (the BOP toolkit's calc_gt_info does the same with a 3x
// canvas); the pose draw guarantees that raster holds the whole silhouette. visib_fract =
// visible pixels / pixels of the padded render, and bbox_obj is the padded render's box in image
// coordinates (it may start left of or above the image). The two renders sample the same
// points, but float rounding of the shifted principal point can move a vertex snap by 1/256 px,
// so on rare pixels they may disagree; visib_fract is capped at 1.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <vector>

#include "engine/geometry.h"
#include "engine/image_io.h"
#include "engine/mask_stats.h"
#include "engine/vk/context.h"

namespace posefree {

// The LINEMOD camera (640x480: fx 572.4114, fy 573.57043, cx 325.2611, cy 242.04899) with its
// field of view mapped onto a width x height image (crop_intrinsics of the whole 640x480 image).
Intrinsics linemod_camera(int width = 640, int height = 480);

struct SynthConfig {
  std::filesystem::path mesh;        // the object's mesh, PLY in mm (copied into models/)
  int obj_id = 1;                    // BOP object id, 1..999999: obj_XXXXXX.ply and scene_gt's obj_id
  std::filesystem::path out;         // dataset root; must be missing or empty unless overwrite
  bool overwrite = false;            // allow a non-empty out: its camera.json, models/, train/ are replaced
  int images = 200;                  // images to render, one object instance each
  int width = 640;                   // image width (pixels)
  int height = 480;                  // image height (pixels)
  Intrinsics K = linemod_camera();   // camera of every image; linemod_camera(width, height) for other sizes
  double min_distance_mm = 600;      // nearest depth of the model's box centre
  double max_distance_mm = 1100;     // farthest depth of the model's box centre
  double centre_margin = 0.5;        // projected centre keeps this x projected radius from the border, in [0, 1]
  int noise_amplitude = 3;           // per-pixel noise, uniform in +-this many levels, 0..64
  uint32_t seed = 1;                 // same seed and config: the same dataset, whatever the batch
  int batch = 8;                     // images per GPU submission (lowered to what the device holds)
};

// What was written for one image (one annotation each).
struct SynthAnnotation {
  int im_id = 0;
  Pose pose;                              // object-to-camera, mm
  std::optional<BoundingBox> bbox_obj;    // box of the whole silhouette; empty when it has no pixel
  std::optional<BoundingBox> bbox_visib;  // box of the visible silhouette; empty when none
  uint32_t px_count_all = 0;              // pixels of the whole silhouette (padded render)
  uint32_t px_count_visib = 0;            // pixels of it inside the image (mask_visib)
  double visib_fract = 0;                 // px_count_visib / px_count_all, at most 1; 0 when empty
};

// Called with done = 0 once the config is checked and the poses drawn, then after each batch
// with the images written so far; total is the number of images.
using SynthProgress = std::function<void(int done, int total)>;

// Renders and writes the dataset; returns its annotations in image order. Throws
// std::invalid_argument for a bad config (checked before anything is written), MeshError for an
// unreadable mesh, std::runtime_error when the output cannot be written or no pose fits.
std::vector<SynthAnnotation> write_synthetic_dataset(vulkan::Context& ctx, const SynthConfig& config,
                                                     const SynthProgress& progress = {});

// A width x height RGB background as described above, drawn from `rng`.
Image8 random_background(int width, int height, std::mt19937& rng);

}  // namespace posefree
