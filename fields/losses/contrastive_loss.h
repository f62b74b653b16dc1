#pragma once
// The instance term: a contrastive loss over pairs of embeddings, on their L2-normalized directions (a pair from one
// mask pulled together, one from two masks pushed past a margin), and its gradient with respect to the embeddings.
#include <Eigen/Dense>

#include <cstdint>
#include <vector>

namespace splatrel {

// U holds 2B embeddings as columns: pair b is (column b, column B + b), one mask where sameMask[b]. Returns
// sum_b |a_b - a_B+b|^2 over same-mask pairs plus sum_b max(0, margin - |a_b - a_B+b|)^2 over the others (a = U's
// columns normalized), and writes dU = the gradient of `weight` times that sum.
double contrastiveLossGradient(const Eigen::MatrixXf& U, const std::vector<uint8_t>& sameMask, float margin, float weight,
                               Eigen::MatrixXf& dU);

}  // namespace splatrel
