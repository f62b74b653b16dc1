#pragma once
// Initial points for what a sparse point cloud misses: a capture's SfM points sit on well-textured surfaces, and the
// thin, dark or rarely seen parts (railings, doors, the far wall) get no Gaussian; neither densification strategy
// grows where no Gaussian is (clone/split and MCMC's relocation both start from existing ones), so those pixels
// train as the background color. Ray seeds put points on training rays through random pixels, with the pixel's
// color, at the depth where the nearest other training views agree with the pixel (a small plane sweep): a seed at a
// guessed depth is a floater in every other view.
#include <glm/glm.hpp>

#include <cstdint>
#include <vector>

#include "engine/io/dataset.h"

namespace splatrel {

struct RaySeeds {
  std::vector<glm::vec3> points, colors;
  size_t tried = 0;  // pixels drawn: the others were covered by the cloud, ambiguous (flat color) or unmatched
};

struct RaySeedOptions {
  int depths = 32;        // candidate depths per pixel, log-spaced over the view's band
  int neighbours = 4;     // training views nearest in camera position the depths are checked against
  float maxCost = 0.08f;  // mean absolute 3x3 patch difference (0..1 per channel) a kept depth may have at most
  float distinct = 0.5f;  // the best depth's cost under this share of the median candidate's
  int drawsPerSeed = 16;  // pixels drawn per seed asked at most
  // Pixels whose cell of coverCell x coverCell pixels, or a neighbour cell, holds a projected cloud point get no
  // seed: the cloud is there already (and what it holds, repetitive texture included, is where a sweep errs). 0: all.
  int coverCell = 8;
};

// Up to `count` seeds over ds.train (views in turn from a random start), each on the ray through a uniformly drawn
// pixel of its view that the cloud does not cover, its depth the candidate in the view's band (the 5th..95th percentile depth of the point cloud's
// points it sees) whose 3x3 patch best matches the patches of the neighbour views there, kept when that match is good
// and distinct; colored by the pixel. Views that see fewer than 16 points get none. Deterministic in `seed`. Empty
// when the dataset has no point cloud.
RaySeeds raySeeds(const Dataset& ds, size_t count, uint32_t seed, const RaySeedOptions& options = {});

}  // namespace splatrel
