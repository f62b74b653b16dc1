#pragma once
// The Gaussians' parameters on the host: one float array per group (means, SH, opacity, scales, rotations, features).
#include <glm/glm.hpp>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace splatrel {

// The optimized parameter groups of a Gaussian, in the order used everywhere (Adam states, PLY, checkpoints).
enum class ParamGroup : int { Means = 0, LogScales, Quats, OpacityLogits, ShCoeffs, Features, Count };
constexpr int kParamGroups = int(ParamGroup::Count);
// Name of a group ("means", "log_scales", ...), for messages and checkpoints.
const char* paramGroupName(ParamGroup g);

// Host copy of the Gaussians, structure of arrays with raw (pre-activation) values:
// log scales, quaternion (w, x, y, z) unnormalized, opacity logit, SH coefficients [16 slots x rgb] and C features.
struct GaussianModel {
  static constexpr int kShSlots = 16;
  size_t count = 0;
  uint32_t featureChannels = 0;
  std::array<std::vector<float>, kParamGroups> data;

  // Floats per Gaussian in group g.
  size_t width(ParamGroup g) const;
  std::vector<float>& group(ParamGroup g) { return data[int(g)]; }
  const std::vector<float>& group(ParamGroup g) const { return data[int(g)]; }
  // Resizes every group to n Gaussians (new entries zero).
  void resize(size_t n);
  // Keeps Gaussians with keep[i] true, in order.
  void compact(const std::vector<uint8_t>& keep);
  // Appends a copy of Gaussian i.
  void appendCopy(size_t i);
  // Throws naming the group and index of the first NaN or infinity.
  void checkFinite(const std::string& what) const;
};

// The opacity activation (the model stores logits) and its inverse.
template <typename T>
T sigmoid(T logit) {
  return T(1) / (T(1) + std::exp(-logit));
}
template <typename T>
T logit(T p) {
  return std::log(p / (T(1) - p));
}

// The rotation of an unnormalized quaternion (w, x, y, z) as stored in the model (column-major glm).
inline glm::mat3 rotationOfQuat(const float* q) {
  glm::vec4 qq(q[0], q[1], q[2], q[3]);
  qq /= glm::length(qq);
  const float w = qq.x, x = qq.y, y = qq.z, z = qq.w;
  return glm::mat3(1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y), 2 * (x * y - w * z), 1 - 2 * (x * x + z * z),
                   2 * (y * z + w * x), 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y));
}

}  // namespace splatrel
