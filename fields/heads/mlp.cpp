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
    // Reduced into an aligned temporary first: Eigen's vectorized row sums on a Map peel by the address's alignment,
    // and std::vector storage is only 16-byte aligned (AVX packets are 32): the bits would vary from run to run.
    const Eigen::VectorXf rowSums = d.rowwise().sum();
    gb += rowSums;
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

Mlp Mlp::withFixedInputs(const std::vector<int>& rows, const Eigen::VectorXf& values) const {
  if (Eigen::Index(rows.size()) != values.size()) throw std::invalid_argument("Mlp: fixed rows and values differ in count");
  std::vector<bool> fixed(size_t(inputs()), false);
  for (int r : rows) {
    if (r < 0 || r >= inputs() || fixed[size_t(r)]) throw std::invalid_argument("Mlp: fixed input row out of range or repeated");
    fixed[size_t(r)] = true;
  }
  std::vector<int> keep;
  for (int r = 0; r < inputs(); ++r)
    if (!fixed[size_t(r)]) keep.push_back(r);
  if (keep.empty()) throw std::invalid_argument("Mlp: every input fixed");
  Mlp m;
  m.sizes_ = sizes_;
  m.sizes_[0] = int(keep.size());
  size_t total = 0;
  for (size_t l = 0; l + 1 < m.sizes_.size(); ++l) {
    m.offsets_.push_back(total);
    total += size_t(m.sizes_[l + 1]) * size_t(m.sizes_[l]) + size_t(m.sizes_[l + 1]);
  }
  m.params_.assign(total, 0.0f);
  m.grads_.assign(total, 0.0f);
  // Layers after the first are copied; the first keeps the free columns and adds W_fixed v to its bias.
  const size_t firstEnd = offsets_.size() > 1 ? offsets_[1] : params_.size();
  std::copy(params_.begin() + long(firstEnd), params_.end(), m.params_.begin() + long(m.offsets_.size() > 1 ? m.offsets_[1] : total));
  Eigen::Map<const Eigen::MatrixXf> W(&params_[offsetW(0)], sizes_[1], sizes_[0]);
  Eigen::Map<Eigen::MatrixXf> W2(&m.params_[m.offsetW(0)], m.sizes_[1], m.sizes_[0]);
  for (size_t k = 0; k < keep.size(); ++k) W2.col(Eigen::Index(k)) = W.col(keep[k]);
  Eigen::Map<Eigen::VectorXf> b2(&m.params_[m.offsetB(0)], m.sizes_[1]);
  b2 = Eigen::Map<const Eigen::VectorXf>(&params_[offsetB(0)], sizes_[1]);
  for (size_t k = 0; k < rows.size(); ++k) b2 += W.col(rows[k]) * values(Eigen::Index(k));
  return m;
}

void Mlp::applyInto(const Eigen::Ref<const Eigen::MatrixXf>& X, Eigen::MatrixXf& h0, Eigen::MatrixXf& h1, Eigen::MatrixXf& Y) const {
  if (X.rows() != inputs()) throw std::invalid_argument("Mlp: input has the wrong number of rows");
  const size_t L = sizes_.size() - 1;
  const Eigen::Index n = X.cols();
  const Eigen::MatrixXf* in = nullptr;
  Eigen::MatrixXf* bufs[2] = {&h0, &h1};
  for (size_t l = 0; l < L; ++l) {
    Eigen::Map<const Eigen::MatrixXf> W(&params_[offsetW(l)], sizes_[l + 1], sizes_[l]);
    Eigen::Map<const Eigen::VectorXf> b(&params_[offsetB(l)], sizes_[l + 1]);
    Eigen::MatrixXf& out = l + 1 == L ? Y : *bufs[l % 2];
    out.resize(sizes_[l + 1], n);
    if (l == 0) out.noalias() = W * X;
    else out.noalias() = W * *in;
    out.colwise() += b;
    if (l + 1 < L) out = out.cwiseMax(0.0f);
    in = &out;
  }
}

Eigen::MatrixXf Mlp::apply(const Eigen::MatrixXf& X) const {
  Eigen::MatrixXf h = applyHidden(X);
  Eigen::MatrixXf y = outputWeights() * h;
  y.colwise() += outputBias();
  return y;
}

}  // namespace splatrel
