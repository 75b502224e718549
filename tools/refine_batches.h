// How posefree refine cuts its poses into batches (each refined in as few submissions as the
// device allows, and saved as one part for --resume: tools/refine_parts.h) and shares them out
// over data-parallel ranks (--nproc, torchrun): whole images only, so that a batch holds every
// estimate of its images.
#pragma once

#include <span>
#include <vector>

#include "envs/episode_source.h"

namespace posefree::cli {

struct RefineBatch {
  std::span<const EpisodeStart> starts;
  int rank = 0;  // the rank that refines it
};

// `starts` (each image's in a run) in `ranks` consecutive runs of images, as even in images as
// can be, each cut into batches of at most `images` whole images (0: one batch per rank), in
// order. Every rank computes the same list; a rank with no image gets no batch.
std::vector<RefineBatch> refine_batches(std::span<const EpisodeStart> starts, size_t images, int ranks = 1);

}  // namespace posefree::cli
