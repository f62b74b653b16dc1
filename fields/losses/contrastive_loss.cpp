#include "fields/losses/contrastive_loss.h"

#include <algorithm>
#include <stdexcept>

namespace splatrel {

double contrastiveLossGradient(const Eigen::MatrixXf& U, const std::vector<uint8_t>& sameMask, float margin, float weight,
                               Eigen::MatrixXf& dU) {
  const Eigen::Index B = Eigen::Index(sameMask.size());
  if (U.cols() != 2 * B) throw std::invalid_argument("contrastiveLossGradient: U must hold two columns per pair");
  double loss = 0;
  Eigen::MatrixXf A(U.rows(), 2 * B);
  Eigen::VectorXf norms(2 * B);
  for (Eigen::Index k = 0; k < 2 * B; ++k) {
    norms(k) = std::max(U.col(k).norm(), 1e-8f);
    A.col(k) = U.col(k) / norms(k);
  }
  Eigen::MatrixXf dA = Eigen::MatrixXf::Zero(U.rows(), 2 * B);
  for (Eigen::Index b = 0; b < B; ++b) {
    Eigen::VectorXf d = A.col(b) - A.col(B + b);
    const float dist = d.norm();
    Eigen::VectorXf g;
    if (sameMask[size_t(b)]) {
      loss += dist * dist;
      g = 2.0f * d;
    } else if (dist < margin) {
      loss += (margin - dist) * (margin - dist);
      g = dist > 1e-8f ? Eigen::VectorXf(-2.0f * (margin - dist) / dist * d) : Eigen::VectorXf::Zero(d.size());
    } else {
      continue;
    }
    dA.col(b) += weight * g;
    dA.col(B + b) -= weight * g;
  }
  dU.resize(U.rows(), 2 * B);
  for (Eigen::Index k = 0; k < 2 * B; ++k) dU.col(k) = (dA.col(k) - A.col(k) * A.col(k).dot(dA.col(k))) / norms(k);
  return loss;
}

}  // namespace splatrel
