#pragma once
// Adam over one flat parameter vector (decoders and other small dense parameters; the Gaussians have their own).
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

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
    out.append(reinterpret_cast<const char*>(&t_), 8);
    out.append(reinterpret_cast<const char*>(m_.data()), m_.size() * 4);
    out.append(reinterpret_cast<const char*>(v_.data()), v_.size() * 4);
  }
  // Reads what save() wrote at `pos` (advanced); throws when the bytes are short.
  void load(const std::string& in, size_t& pos) {
    const size_t need = 8 + 8 * m_.size();
    if (pos + need > in.size()) throw std::runtime_error("optimizer state is truncated");
    std::memcpy(&t_, in.data() + pos, 8);
    std::memcpy(m_.data(), in.data() + pos + 8, m_.size() * 4);
    std::memcpy(v_.data(), in.data() + pos + 8 + m_.size() * 4, v_.size() * 4);
    pos += need;
  }

 private:
  std::vector<float> m_, v_;
  int64_t t_ = 0;
};

}  // namespace splatrel
