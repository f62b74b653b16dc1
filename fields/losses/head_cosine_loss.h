#pragma once
// The cosine terms of the field's heads, composed by RelationFieldObjective: the factorized relation term and the
// semantic term (a head's outputs against unit targets, through the head) and the conditioned designs' projected
// term (a blended or rendered head feature, projected to the relation basis).
#include <Eigen/Dense>

#include <vector>

#include "fields/heads/mlp.h"

namespace splatrel {

// Forward of `head` on X (inputs x B); column b's output against the unit *targets[b] with weight weights[b].
// Returns sum_b weights[b] (1 - cos_b); writes the head's parameter gradients (zeroed first) and dX, the gradient
// of scale x that sum with respect to X.
double headCosineLoss(Mlp& head, const Eigen::MatrixXf& X, const std::vector<const Eigen::VectorXf*>& targets,
                      const std::vector<float>& weights, float scale, Eigen::MatrixXf& dX);

// z = P r against the unit t: returns cos(z, t), writes dz = gradScale x dcos/dz and adds dz r^T into dProj (the
// gradient with respect to r, P^T dz, is the caller's: it adds it where the feature came from).
float projectedCosineLoss(const Eigen::MatrixXf& P, const Eigen::Ref<const Eigen::VectorXf>& r, const Eigen::VectorXf& t, float gradScale,
                          Eigen::VectorXf& dz, Eigen::MatrixXf& dProj);

}  // namespace splatrel
