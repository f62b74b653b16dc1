#pragma once
// RUN/checkpoint.bin: what a fit needs to go on where it stopped (docs/formats.md). The trainer writes one every
// --checkpoint-every steps and `fit` resumes from it.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/raster/gaussian_model.h"

namespace splatrel {

using AdamMoments = std::array<std::array<std::vector<float>, 2>, kParamGroups>;  // per group: first, second

// The state of a fit's optional parts, each its own section (empty: the run has no such part).
struct CheckpointSections {
  std::string objective;        // the feature objective's own bytes
  std::string appearance;       // the per-view appearance transforms (--appearance)
  std::vector<float> filter3d;  // the 3D smoothing filter's size per Gaussian (--filter-3d)
  std::string background;       // the learned background color and its Adam (--learn-background)
};

struct Checkpoint {
  int step = 0;
  GaussianModel model;
  AdamMoments moments;           // each as large as its group's data (or empty: not stepped yet)
  std::vector<float> gradAccum;  // densification statistics, one per Gaussian
  std::vector<uint32_t> visibleCount;
  CheckpointSections sections;
};

// Writes atomically (temp file + rename).
void writeCheckpoint(const std::string& path, int step, const GaussianModel& model, const AdamMoments& moments,
                     const std::vector<float>& gradAccum, const std::vector<uint32_t>& visibleCount,
                     const CheckpointSections& sections = {});
// Reads and checks a checkpoint: every size against the Gaussian count and the file's length before anything is
// allocated, every value finite. Throws std::runtime_error naming the file and the field.
Checkpoint readCheckpoint(const std::string& path);

}  // namespace splatrel
