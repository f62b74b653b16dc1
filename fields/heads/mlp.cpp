#include "fields/heads/mlp.h"

#include <cmath>
#include <random>
#include <stdexcept>

namespace splatrel {

Mlp::Mlp(std::vector<int> sizes, uint32_t seed) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) throw std::invalid_argument("Mlp: needs at least inputs and outputs");
  for (int s : sizes_)
    if (s < 1) throw std::invalid_argument("Mlp: layer sizes must be positive");
  size_t total = 0;
  for (size_t l = 0; l + 1 < sizes_.size(); ++l) {
    offsets_.push_back(total);
    total += size_t(sizes_[l + 1]) * size_t(sizes_[l]) + size_t(sizes_[l + 1]);
  }
  params_.assign(total, 0.0f);
  grads_.assign(total, 0.0f);
  std::mt19937 rng(seed);
  for (size_t l = 0; l + 1 < sizes_.size(); ++l) {
    const float bound = std::sqrt(6.0f / float(sizes_[l]));
    std::uniform_real_distribution<float> u(-bound, bound);
    const size_t nW = size_t(sizes_[l + 1]) * size_t(sizes_[l]);
    for (size_t i = 0; i < nW; ++i) params_[offsetW(l) + i] = u(rng);
  }
}

const Eigen::MatrixXf& Mlp::forward(const Eigen::MatrixXf& X) {
  if (X.rows() != inputs()) throw std::invalid_argument("Mlp: input has the wrong number of rows");
  const size_t L = sizes_.size() - 1;
  acts_.resize(L + 1);
  acts_[0] = X;
  for (size_t l = 0; l < L; ++l) {
    Eigen::Map<const Eigen::MatrixXf> W(&params_[offsetW(l)], sizes_[l + 1], sizes_[l]);
    Eigen::Map<const Eigen::VectorXf> b(&params_[offsetB(l)], sizes_[l + 1]);
    acts_[l + 1].noalias() = W * acts_[l];
    acts_[l + 1].colwise() += b;
    if (l + 1 < L) acts_[l + 1] = acts_[l + 1].cwiseMax(0.0f);
  }
  return acts_[L];
}

Eigen::MatrixXf Mlp::backward(const Eigen::MatrixXf& dY) {
  const size_t L = sizes_.size() - 1;
  if (acts_.size() != L + 1 || dY.rows() != outputs() || dY.cols() != acts_[L].cols())
    throw std::invalid_argument("Mlp: backward without a matching forward");
  Eigen::MatrixXf d = dY;
  for (size_t l = L; l-- > 0;) {
    Eigen::Map<const Eigen::MatrixXf> W(&params_[offsetW(l)], sizes_[l + 1], sizes_[l]);
    Eigen::Map<Eigen::MatrixXf> gW(&grads_[offsetW(l)], sizes_[l + 1], sizes_[l]);
    Eigen::Map<Eigen::VectorXf> gb(&grads_[offsetB(l)], sizes_[l + 1]);
    gW.noalias() += d * acts_[l].transpose();
    gb += d.rowwise().sum();
    Eigen::MatrixXf dIn = W.transpose() * d;
    if (l > 0) dIn = (acts_[l].array() > 0.0f).select(dIn, 0.0f);
    d.swap(dIn);
  }
  return d;
}

Eigen::MatrixXf Mlp::applyHidden(const Eigen::MatrixXf& X) const {
  if (X.rows() != inputs()) throw std::invalid_argument("Mlp: input has the wrong number of rows");
  const size_t L = sizes_.size() - 1;
  Eigen::MatrixXf a = X;
  for (size_t l = 0; l + 1 < L; ++l) {
    Eigen::Map<const Eigen::MatrixXf> W(&params_[offsetW(l)], sizes_[l + 1], sizes_[l]);
    Eigen::Map<const Eigen::VectorXf> b(&params_[offsetB(l)], sizes_[l + 1]);
    Eigen::MatrixXf n = W * a;
    n.colwise() += b;
    a = n.cwiseMax(0.0f);
  }
  return a;
}

Eigen::Map<const Eigen::MatrixXf> Mlp::outputWeights() const {
  const size_t l = sizes_.size() - 2;
  return Eigen::Map<const Eigen::MatrixXf>(&params_[offsetW(l)], sizes_[l + 1], sizes_[l]);
}

Eigen::Map<const Eigen::VectorXf> Mlp::outputBias() const {
  const size_t l = sizes_.size() - 2;
  return Eigen::Map<const Eigen::VectorXf>(&params_[offsetB(l)], sizes_[l + 1]);
}

Eigen::MatrixXf Mlp::apply(const Eigen::MatrixXf& X) const {
  Eigen::MatrixXf h = applyHidden(X);
  Eigen::MatrixXf y = outputWeights() * h;
  y.colwise() += outputBias();
  return y;
}

}  // namespace splatrel
