// Synthetic training data in the BOP format, for objects that have no real images and for the
// built-in demo: meshes rendered at random poses over random backgrounds, one object per image
// by default, or scenes of several objects that occlude each other, with occluders, a random
// light and rotations like those of a real dataset.
//
// Layout written under SynthConfig::out (readable by BopDataset::open({out, "train"})):
//   camera.json                                    image size, intrinsics, depth_scale 0.1
//   models/obj_XXXXXX.ply, models/models_info.json every object's mesh (a copy) and its diameter
//                                                  and bounds (computed from the mesh)
//   train/000001/rgb/IIIIII.png                    the objects composited over the background
//   train/000001/mask/IIIIII_GGGGGG.png            instance G's whole silhouette in the image,
//                                                  as if nothing hid it, 0/255
//   train/000001/mask_visib/IIIIII_GGGGGG.png      the part of it that is seen, 0/255
//   train/000001/depth/IIIIII.png                  the depth map, 16-bit, in units of
//                                                  scene_camera's depth_scale (0.1 mm)
//   train/000001/scene_gt.json, scene_camera.json, scene_gt_info.json
// Image ids I run from 0; G is the instance's position in its image's scene_gt.json list. The
// depth map holds the camera Z of the nearest instance where one is seen and 0 (no measurement,
// as a depth sensor leaves it) on the background and on the occluders, which are paint, not
// geometry: BOP's VSD counts an object visible where the test depth is missing.
//
// Objects: one mesh (SynthConfig::mesh, obj_id), or (mesh, id) pairs (meshes), or the objects
// of a BOP models folder (models, optionally a subset of its ids: objects). Each image holds
// per_image instances of distinct objects, drawn uniformly from the list (all of them, in list
// order, when the list is no longer than per_image). All of a batch's instances are drawn in one
// submission from one mesh table.
//
// Poses, per instance: rotation uniform on SO(3), or (rotations) one of that object's
// ground-truth rotations in a BOP dataset split, chosen uniformly and turned about a uniformly
// random axis by an angle ~ N(0, rotation_spread_deg), so that the views are those a real scene
// shows (table tops are seen from above) but not copies of them; the depth of the model's
// bounding-box centre uniform in [min_distance_mm, max_distance_mm]; its projection uniform over
// the image less a margin of centre_margin times the object's projected radius, so the object
// is mostly in view but may be cut by the border. A draw is repeated while the model's box is
// not wholly in front of the near plane and inside the padded raster below, and while its
// projected bounding box (of the mesh's vertices) overlaps one of an instance already placed in
// that image by more than max_overlap of the smaller box: occlusion is wanted, total occlusion
// is not.
//
// Backgrounds: photographs (SynthConfig::backgrounds; e.g. a real dataset's training frames, so
// that a policy sees real clutter and lighting around its synthetic objects, never its held-out
// frames), or random_background: a bilinear blend of four random corner colours, overlaid
// with 20-60 random ellipses from 1% to 35% of the image across (log-uniform, so many are at the
// scale of the object's parts); each has a smooth colour ramp or, one in three, stripes 3-30 px
// apart, and a hard or soft (up to 4 px) edge. Then uniform per-pixel noise goes over the whole
// composite, objects and occluders included. So none of colour, smoothness, fine detail, edge
// sharpness or noise level tells object from background; shape and shading do, which is what a
// pose method should use. About 7 ms for 640x480 on one core of this project's machine.
//
// Shading: the renderer's headlight (engine/image_export.h), or with `lighting` one random light
// per image: a directional light within 60 deg of the camera's view direction (uniform over that
// cap), an ambient term uniform in [0.2, 0.5], a diffuse intensity uniform in [0.6, 1.2], and a
// per-channel colour gain uniform in [0.85, 1.15] on the objects' colour.
//
// Composition: every instance is rendered as if alone (mask, depth, colour) and each pixel
// shows the nearest surface among them (ties go to the earlier instance). Then `occluders`
// flat-coloured shapes, ellipses or star-shaped polygons (half each) 5-25% of the image's
// smaller side across, are painted over it, each centred, with probability 1/2, on a random
// visible pixel of a random instance, else anywhere in the image. An instance's mask_visib is
// where it is the nearest surface and no occluder covers it.
//
// Visibility: each pose is also rendered alone into a raster padded by half the image size on
// every side at the same pixel scale (the BOP toolkit's calc_gt_info does the same with a 3x
// canvas); the pose draw guarantees that raster holds the whole silhouette. px_count_all counts
// that render's pixels, px_count_visib mask_visib's, visib_fract = px_count_visib / px_count_all,
// bbox_obj is the padded render's box in image coordinates (it may start left of or above the
// image) and bbox_visib mask_visib's box. The two renders sample the same points, but float
// rounding of the shifted principal point can move a vertex snap by 1/256 px, so on rare pixels
// they may disagree; visib_fract is capped at 1.
//
// Random streams: the seed decides everything, whatever the batch. Objects and poses come from
// one stream over all images; each image's background and noise, occluders and light from
// three streams of their own, so that turning occluders or lighting on changes no other draw.
// One object per image with the defaults writes what this generator wrote before it made
// scenes, byte for byte, plus mask/ (then equal to mask_visib/).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "engine/geometry.h"
#include "engine/image_io.h"
#include "engine/mask_stats.h"
#include "engine/vk/context.h"

namespace posefree {

// The LINEMOD camera (640x480: fx 572.4114, fy 573.57043, cx 325.2611, cy 242.04899) with its
// field of view mapped onto a width x height image (crop_intrinsics of the whole 640x480 image).
Intrinsics linemod_camera(int width = 640, int height = 480);

// One object given by its mesh.
struct SynthObject {
  std::filesystem::path mesh;  // PLY in mm (copied into models/)
  int obj_id = 1;              // BOP object id, 1..999999
};

struct SynthConfig {
  std::filesystem::path mesh;        // the object's mesh, PLY in mm (copied into models/), when
                                     // neither `models` nor `meshes` is given
  int obj_id = 1;                    // BOP object id, 1..999999: obj_XXXXXX.ply and scene_gt's obj_id
  std::filesystem::path out;         // dataset root; must be missing or empty unless overwrite
  bool overwrite = false;            // allow a non-empty out: its camera.json, models/, train/ are replaced
  int images = 200;                  // images to render
  int width = 640;                   // image width (pixels)
  int height = 480;                  // image height (pixels)
  Intrinsics K = linemod_camera();   // camera of every image; linemod_camera(width, height) for other sizes
  double min_distance_mm = 600;      // nearest depth of the model's box centre
  double max_distance_mm = 1100;     // farthest depth of the model's box centre
  double centre_margin = 0.5;        // projected centre keeps this x projected radius from the border, in [0, 1]
  int noise_amplitude = 3;           // per-pixel noise, uniform in +-this many levels, 0..64
  uint32_t seed = 1;                 // same seed and config: the same dataset, whatever the batch
  int batch = 8;                     // images per GPU submission (lowered to what the device holds)

  // Scenes (the defaults keep one object per image, headlight, uniform rotations).
  std::filesystem::path models;      // a BOP models folder (models_info.json, obj_XXXXXX.ply):
                                     // its objects instead of mesh and obj_id
  std::vector<int> objects;          // the ids of `models` to use, in this order; empty: all
  std::vector<SynthObject> meshes;   // or these objects instead of mesh and obj_id (not with models)
  int per_image = 1;                 // instances per image (distinct objects), 1..100
  double max_overlap = 0.5;          // most two instances' projected boxes may overlap, as a
                                     // fraction of the smaller box, in [0, 1]
  std::filesystem::path rotations;   // BOP dataset whose ground-truth rotations are drawn from
                                     // (perturbed); empty: uniform on SO(3)
  std::string rotations_split = "test";  // its split
  double rotation_spread_deg = 15;   // standard deviation of the perturbation angle, 0..180
  int occluders = 0;                 // occluding shapes per image, 0..100
  bool lighting = false;             // a random light per image instead of the headlight
  std::filesystem::path camera;      // a BOP camera.json (width, height, fx, fy, cx, cy): when
                                     // given, it replaces width, height and K
  // Real photographs to draw the backgrounds from instead of random_background: PNG or JPEG
  // files, or folders of them (every .png, .jpg and .jpeg inside, in name order). Each image
  // takes one, chosen uniformly, flipped left-right with probability 1/2 and resized
  // (bilinear) to width x height when its size differs. Empty: random backgrounds.
  std::vector<std::filesystem::path> backgrounds;
};

// One object instance of one image, as written.
struct SynthAnnotation {
  int im_id = 0;
  int gt_index = 0;                       // its position in the image's scene_gt.json list
  int obj_id = 0;
  Pose pose;                              // object-to-camera, mm
  std::optional<BoundingBox> bbox_obj;    // box of the whole silhouette; empty when it has no pixel
  std::optional<BoundingBox> bbox_visib;  // box of the visible silhouette; empty when none
  uint32_t px_count_all = 0;              // pixels of the whole silhouette (padded render)
  uint32_t px_count_visib = 0;            // pixels of mask_visib
  double visib_fract = 0;                 // px_count_visib / px_count_all, at most 1; 0 when empty
};

// Called with done = 0 once the config is checked and the poses drawn, then after each batch
// with the images written so far; total is the number of images.
using SynthProgress = std::function<void(int done, int total)>;

// Renders and writes the dataset; returns its annotations in image order, then scene_gt order.
// Throws std::invalid_argument for a bad config, a bad camera file, models folder or rotations
// dataset (all checked before anything is written), MeshError for an unreadable mesh,
// std::runtime_error when the output cannot be written or no pose fits.
std::vector<SynthAnnotation> write_synthetic_dataset(vulkan::Context& ctx, const SynthConfig& config,
                                                     const SynthProgress& progress = {});

// A width x height RGB background as described above, drawn from `rng`.
Image8 random_background(int width, int height, std::mt19937& rng);

}  // namespace posefree
