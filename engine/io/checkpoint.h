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

struct Checkpoint {
  int step = 0;
  GaussianModel model;
  AdamMoments moments;           // each as large as its group's data (or empty: not stepped yet)
  std::vector<float> gradAccum;  // densification statistics, one per Gaussian
  std::vector<uint32_t> visibleCount;
  std::string objectiveState;   // the feature objective's own bytes (empty without one)
  std::string appearanceState;  // the per-view appearance transforms (empty without them)
  std::vector<float> filter3d;  // the 3D smoothing filter's size per Gaussian (empty without it)
  std::string backgroundState;  // the learned background color and its Adam (empty without --learn-background)
};

// Writes atomically (temp file + rename).
void writeCheckpoint(const std::string& path, int step, const GaussianModel& model, const AdamMoments& moments,
                     const std::vector<float>& gradAccum, const std::vector<uint32_t>& visibleCount, const std::string& objectiveState,
                     const std::string& appearanceState = "", const std::vector<float>& filter3d = {},
                     const std::string& backgroundState = "");
// Reads and checks a checkpoint: every size against the Gaussian count and the file's length before anything is
// allocated, every value finite. Throws std::runtime_error naming the file and the field.
Checkpoint readCheckpoint(const std::string& path);

}  // namespace splatrel
