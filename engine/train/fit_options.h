#pragma once
// The options of a fit (one table: flags, config keys, defaults, ranges) and the refinement schedule they imply.
#include <glm/glm.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

#include "engine/io/dataset.h"
#include "engine/options/option_table.h"
#include "engine/optim/adam.h"

namespace splatrel {

// Everything that shapes a fit; saved to RUN/config.json. The defaults are these initializers, and only these:
// fitOptionTable() shows them in the usage text and writes them to the config.
struct FitOptions {
  // auto, capture or classic (engine/train/fit_preset.h); the initializers below are the classic set.
  std::string preset = "auto";
  int steps = 7000;
  uint32_t seed = 0;
  size_t maxGaussians = 300000;  // hard cap, checked at init and at every densification
  size_t initPoints = 50000;     // random init count (when there is no point cloud or init = random)
  size_t initRays = 0;           // with the point cloud: this many more points on training rays (ray_seeds.h)
  std::string init = "auto";     // auto (points if the dataset has them), random, points
  std::string initPly;           // start from this 3DGS PLY (a splat one already has) instead of init
  bool freezeGeometry = false;   // with initPly: only the feature channels train (no densification)
  int shDegree = 3;
  int shInterval = 1000;  // raise the SH degree every this many steps
  double ssimLambda = 0.2;
  uint32_t featureChannels = 0;
  bool featuresMoveGeometry = false;  // the feature losses' gradients also reach the geometry (through alpha)
  glm::vec3 background{1.0f};
  // Real captures: a random background color per step (nothing can stay see-through and take the background's
  // color), and a per-view affine color transform for exposure and white balance (engine/optim/appearance.h).
  bool randomBackground = false;
  // Real captures: the background color is learned (an opaque photo shows no background; where the Gaussians leave
  // a pixel see-through it takes this color, which the loss fits instead of a fixed white).
  bool learnBackground = false;
  double backgroundLr = 0.01;
  std::string appearance = "none";  // none, affine
  double appearanceLr = 0.001;
  double appearanceIdentity = 0.01;  // weight of the pull toward identity, per unit of the loss
  bool appearanceRecenter = false;   // fold the transforms' mean into the colors every refinement interval (docs/perf.md)
  bool filter3d = false;             // mip-splatting's 3D smoothing filter (engine/train/filter3d.h), baked into the PLY
  // Densification: "default" (3DGS / gsplat's default strategy: clone, split, prune, opacity resets) or "mcmc"
  // (engine/train/mcmc.h: relocation, growth by opacity up to --max-gaussians, position noise, L1 terms).
  std::string strategy = "default";
  double mcmcNoiseLr = 5e5;
  double mcmcGrowth = 0.05;                   // mcmc: each refinement adds this share of the count (up to --max-gaussians)
  double opacityReg = 0.01, scaleReg = 0.01;  // mcmc: weights of the mean opacity and mean scale in the loss
  double gradThreshold = 0.0002;
  // default strategy: densify by the sum of each pixel's |dL/dmean2d| (gsplat's absgrad; its threshold 0.0008)
  bool absgrad = false;
  double pruneOpacity = 0.005;
  double growScale3d = 0.01;  // times the extent: clone below, split above
  double pruneScale3d = 0.1;  // times the extent: prune larger after the first opacity reset
  int refineStart = 500, refineStop = 15000, refineEvery = 100, resetEvery = 3000;
  double refineTail = 0.2;  // share of the run at its end without densification or pruning
  int checkpointEvery = 1000;
  int logEvery = 100;
  LearningRates lr;
};

// Checks what one flag cannot: relations between options. Throws naming the flags.
void validate(const FitOptions& o);

// The fit's options: flag, config key, default, help.
const options::Table<FitOptions>& fitOptionTable();
// The dataset reader's options that a fit records (downscale, held-out views).
const options::Table<DatasetOptions>& datasetOptionTable();

// When densification, pruning and opacity resets run. A run never ends on a model that still has to recover from a
// reset: resets stop at resetEnd = min(refineStop, steps - steps / 5), so the last fifth of every run is free of
// them (3DGS and gsplat stop at half of their 30k steps for the same reason). Densification and pruning stop at
// end = min(refineStop, steps - refineTail x steps).
struct RefineSchedule {
  int start = 0, end = 0, resetEnd = 0, every = 1, resetEvery = 1;
  static RefineSchedule of(const FitOptions& o);
  // Whether the step from `step` to step + 1 gathers the 2D gradient statistics that densification reads.
  bool gathers(int step) const { return step < end; }
  // Densify + prune after the step that made the step count `s`.
  bool refines(int s) const { return s > start && s < end && s % every == 0; }
  // Opacity reset after the step that made the step count `s` (after that step's densification).
  bool resets(int s) const { return s > 0 && s < resetEnd && s % resetEvery == 0; }
};

}  // namespace splatrel
