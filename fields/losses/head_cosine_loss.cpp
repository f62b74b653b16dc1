#include "fields/losses/head_cosine_loss.h"

#include <stdexcept>

#include "fields/losses/cosine_loss.h"

namespace splatrel {

double headCosineLoss(Mlp& head, const Eigen::MatrixXf& X, const std::vector<const Eigen::VectorXf*>& targets,
                      const std::vector<float>& weights, float scale, Eigen::MatrixXf& dX) {
  const Eigen::Index B = X.cols();
  if (targets.size() != size_t(B) || weights.size() != size_t(B))
    throw std::invalid_argument("headCosineLoss: " + std::to_string(B) + " columns, " + std::to_string(targets.size()) + " targets, " +
                                std::to_string(weights.size()) + " weights");
  const Eigen::MatrixXf& Y = head.forward(X);
  Eigen::MatrixXf dY(Y.rows(), B);
  double loss = 0;
  for (Eigen::Index b = 0; b < B; ++b) {
    const float w = weights[size_t(b)];
    loss += w * (1.0f - cosineLossGradient(Y.col(b), *targets[size_t(b)], -w * scale, dY.col(b)));
  }
  head.zeroGrads();
  dX = head.backward(dY);
  return loss;
}

float projectedCosineLoss(const Eigen::MatrixXf& P, const Eigen::Ref<const Eigen::VectorXf>& r, const Eigen::VectorXf& t, float gradScale,
                          Eigen::VectorXf& dz, Eigen::MatrixXf& dProj) {
  const Eigen::VectorXf z = P * r;
  dz.resize(z.size());
  const float c = cosineLossGradient(z, t, gradScale, dz);
  dProj.noalias() += dz * r.transpose();
  return c;
}

}  // namespace splatrel
