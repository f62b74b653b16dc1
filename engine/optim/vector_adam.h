#pragma once
// Adam over one flat parameter vector (decoders and other small dense parameters; the Gaussians have their own).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/io/byte_io.h"

namespace splatrel {

class VectorAdam {
 public:
  explicit VectorAdam(size_t n = 0) : m_(n, 0.0f), v_(n, 0.0f) {}
  // One update of p by g at learning rate lr (beta 0.9 / 0.999, eps 1e-8); counts its own steps.
  void step(std::vector<float>& p, const std::vector<float>& g, double lr) {
    if (p.size() != m_.size() || g.size() != p.size()) throw std::logic_error("VectorAdam: size mismatch");
    ++t_;
    const float c1 = float(1 - std::pow(0.9, double(t_))), c2 = float(1 - std::pow(0.999, double(t_)));
    const float rate = float(lr);
    for (size_t i = 0; i < p.size(); ++i) {
      m_[i] = 0.9f * m_[i] + 0.1f * g[i];
      v_[i] = 0.999f * v_[i] + 0.001f * g[i] * g[i];
      p[i] -= rate * (m_[i] / c1) / (std::sqrt(v_[i] / c2) + 1e-8f);
    }
  }
  int64_t steps() const { return t_; }
  // State for checkpoints: step count and both moments.
  void save(std::string& out) const {
    ByteWriter w(out);
    w.scalar(t_);
    w.array(m_);
    w.array(v_);
  }
  // Reads what save() wrote; the reader names the file and the field where the bytes are short.
  void load(ByteReader& in) {
    const int64_t t = in.scalar<int64_t>("the optimizer's step count");
    if (t < 0) in.fail("negative optimizer step count");
    in.into(m_.data(), m_.size(), "the optimizer's first moments");
    in.into(v_.data(), v_.size(), "the optimizer's second moments");
    t_ = t;
  }

 private:
  std::vector<float> m_, v_;
  int64_t t_ = 0;
};

}  // namespace splatrel
