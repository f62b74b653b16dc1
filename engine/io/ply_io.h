#pragma once
// 3DGS PLY in and out (the layout SuperSplat, gsplat and nerfstudio read, plus labelled extra properties) and .splat.
#include <string>
#include <vector>

#include "engine/raster/gaussian_model.h"

namespace splatrel {

// One extra property per Gaussian (a per-Gaussian score or label that viewers can color by): float, or int32 for
// labels (instance and class ids), which viewers and filters read as integers.
struct PlyProperty {
  std::string name;
  std::vector<float> values;
  bool integer = false;  // written as "property int" (values rounded)
};

// Writes the standard 3DGS PLY (binary little endian float32: x y z nx ny nz f_dc_0..2 f_rest_* opacity scale_0..2
// rot_0..3, raw values) with SH up to `shDegree`, plus feat_0..feat_{C-1} for the feature channels, then the
// `extra` properties in order. Atomic.
void writeGaussianPly(const std::string& path, const GaussianModel& m, int shDegree, const std::vector<PlyProperty>& extra = {});
// Reads a 3DGS PLY written by splatrel or another trainer (extra properties feat_* become features). The properties
// it reads must be float32; others of any fixed-size scalar type (a labelled PLY's int ids) are skipped.
GaussianModel readGaussianPly(const std::string& path, int* shDegree = nullptr);
// Writes the antimatter15 `.splat` format (32 bytes per splat, sorted by size x opacity). Atomic.
void writeSplatFile(const std::string& path, const GaussianModel& m);

}  // namespace splatrel
