#include "engine/optim/learned_background.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace splatrel {

LearnedBackground::LearnedBackground(const glm::vec3& start, double lr) : rgb_{start.x, start.y, start.z}, lr_(lr) {}

glm::dvec3 LearnedBackground::gradient(const std::vector<float>& gradRgb, const std::vector<float>& rgbt) {
  const size_t P = rgbt.size() / 4;
  if (gradRgb.size() != P * 3) throw std::logic_error("LearnedBackground::gradient: sizes differ");
  glm::dvec3 g(0.0);
  for (size_t p = 0; p < P; ++p) {
    const double T = rgbt[p * 4 + 3];
    for (int k = 0; k < 3; ++k) g[k] += double(gradRgb[p * 3 + size_t(k)]) * T;
  }
  return g;
}

void LearnedBackground::step(const glm::dvec3& grad) {
  adam_.step(rgb_, {float(grad.x), float(grad.y), float(grad.z)}, lr_);
  for (float& c : rgb_) c = std::clamp(c, 0.0f, 1.0f);
}

std::string LearnedBackground::save() const {
  std::string out(reinterpret_cast<const char*>(rgb_.data()), 12);
  adam_.save(out);
  return out;
}

void LearnedBackground::load(const std::string& b, const std::string& where) {
  if (b.size() != 12 + 8 + 24)
    throw std::runtime_error(where + ": the learned background's state has " + std::to_string(b.size()) + " bytes, not 44");
  ByteReader in(b, where);
  const std::vector<float> rgb = in.array<float>(3, "the learned background color");
  for (float c : rgb)
    if (!(c >= 0.0f && c <= 1.0f)) throw std::runtime_error(where + ": the learned background color is not in [0, 1]");
  adam_.load(in);
  rgb_ = rgb;
}

}  // namespace splatrel
