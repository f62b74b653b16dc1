#pragma once
// dL/d(SH coefficients) of a backward in the form the device leaves it: dL/d(rgb) per Gaussian and the direction it
// was seen from. The full gradient is 48 floats per Gaussian; written out and read back by Adam it is the largest
// host traffic of a step (96 MB each way at 500k Gaussians), so Adam expands the rows 64 Gaussians at a time as it
// updates them.
#include <cstddef>
#include <vector>

namespace splatrel {

struct ShGradientRows {
  std::vector<float> rgb;  // n x 3: dL/d(color) of each Gaussian
  std::vector<float> dir;  // n x 3: the unit direction from the camera center to its mean
  int degree = 0;          // the SH degree rendered (basis values above it are zero)
  size_t count() const { return rgb.size() / 3; }
  // Gaussian g's 48 values in the ShCoeffs layout (slot k, channel j at 3 k + j): Y_k(dir) dL/d(rgb_j).
  void row(size_t g, float* out) const;
};

}  // namespace splatrel
