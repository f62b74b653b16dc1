#pragma once
// The learned background color (`fit --learn-background`). A photo has no background: where the Gaussians leave a
// pixel see-through (a region few training views see), a fixed white background is what the loss pulls those
// Gaussians toward and what a held-out view shows there. Learning the color instead lets those pixels take the
// color the photos need. The rasterizer composites color = sum_i w_i c_i + T bg (T: the light left after the last
// Gaussian), so dL/dbg = sum over pixels of dL/dcolor T. Three floats with their own Adam; kept in [0, 1].
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "engine/optim/vector_adam.h"

namespace splatrel {

class LearnedBackground {
 public:
  explicit LearnedBackground(const glm::vec3& start = glm::vec3(1.0f), double lr = 0.01);
  glm::vec3 color() const { return glm::vec3(rgb_[0], rgb_[1], rgb_[2]); }

  // dL/dbg from interleaved dL/d(rgb) and the forward's interleaved RGBT, summed in double (the same bits for the
  // same image at any thread count or size).
  static glm::dvec3 gradient(const std::vector<float>& gradRgb, const std::vector<float>& rgbt);
  // One Adam step by dL/dbg; the color then clamped to [0, 1].
  void step(const glm::dvec3& grad);

  // For checkpoints: the color and its Adam state.
  std::string save() const;
  void load(const std::string& bytes, const std::string& where);

 private:
  std::vector<float> rgb_;
  VectorAdam adam_{3};
  double lr_;
};

}  // namespace splatrel
