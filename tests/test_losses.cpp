// The field's loss terms on their own (fields/losses/): each gradient against central finite differences.
#include <catch2/catch.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "fields/losses/contrastive_loss.h"
#include "fields/losses/cosine_loss.h"
#include "fields/losses/head_cosine_loss.h"

using namespace splatrel;

TEST_CASE("cosine loss: w (1 - cos) and its gradient match finite differences", "[gradients][fields]") {
  Eigen::VectorXd y(5), t(5);
  y << 0.3, -1.2, 0.7, 2.0, -0.4;
  t << 0.5, 0.1, -0.3, 0.8, 0.2;
  t.normalize();
  const float w = 0.7f;
  const Eigen::VectorXf yf = y.cast<float>(), tf = t.cast<float>();
  Eigen::VectorXf grad(5);
  const float c = cosineLossGradient(yf, tf, -w, grad);
  CHECK(c == Approx(y.dot(t) / y.norm()).epsilon(1e-5));
  auto loss = [&](const Eigen::VectorXd& v) { return w * (1.0 - v.dot(t) / v.norm()); };
  for (int k = 0; k < 5; ++k) {
    Eigen::VectorXd a = y, b = y;
    a[k] += 1e-6, b[k] -= 1e-6;
    CHECK(grad[k] == Approx((loss(a) - loss(b)) / 2e-6).margin(1e-5));
  }
  // Into a column of a matrix, as the objective writes it.
  Eigen::MatrixXf Y = Eigen::MatrixXf::Zero(5, 2), dY = Eigen::MatrixXf::Zero(5, 2);
  Y.col(1) = yf;
  cosineLossGradient(Y.col(1), tf, -w, dY.col(1));
  CHECK((dY.col(1) - grad).norm() == 0.0f);
  CHECK(dY.col(0).norm() == 0.0f);
}

TEST_CASE("cosine loss: a prediction of (near) zero length gives cos 0 and a zero gradient, not an overflow", "[fields]") {
  Eigen::VectorXf t = Eigen::VectorXf::Ones(4).normalized(), grad(4);
  for (float scale : {0.0f, 1e-9f, 1e-7f}) {
    const Eigen::VectorXf y = Eigen::VectorXf::Constant(4, scale);
    grad.setConstant(7.0f);
    CHECK(cosineLossGradient(y, t, -1.0f, grad) == 0.0f);
    CHECK(grad.norm() == 0.0f);
  }
  const Eigen::VectorXf y = Eigen::VectorXf::Constant(4, 1e-5f);  // short but with a direction: the usual gradient, finite
  CHECK(cosineLossGradient(y, t, -1.0f, grad) == Approx(1.0f));
  CHECK(std::isfinite(grad.norm()));
  const Eigen::VectorXf bad = Eigen::VectorXf::Constant(4, std::nanf(""));
  CHECK(cosineLossGradient(bad, t, -1.0f, grad) == 0.0f);
  CHECK(grad.norm() == 0.0f);
}

TEST_CASE("contrastive loss: the instance term and its gradient match finite differences", "[gradients][fields]") {
  // Three pairs: one mask (pulled together), two masks under the margin (pushed apart), two masks past it (nothing).
  Eigen::MatrixXd U(4, 6);
  U << 0.9, 0.2, 1.0, 0.8, -0.3, -1.0,  //
      0.1, 0.7, -0.2, 0.3, 0.9, 0.1,    //
      -0.4, 0.1, 0.3, -0.5, 0.2, 0.2,   //
      0.2, -0.6, 0.1, 0.4, 0.5, 0.0;
  const std::vector<uint8_t> same = {1, 0, 0};
  const float margin = 1.2f, weight = 0.4f;
  auto loss = [&](const Eigen::MatrixXd& X) {
    double sum = 0;
    for (int b = 0; b < 3; ++b) {
      const double dist = (X.col(b).normalized() - X.col(3 + b).normalized()).norm();
      sum += same[size_t(b)] ? dist * dist : std::pow(std::max(0.0, double(margin) - dist), 2.0);
    }
    return weight * sum;
  };
  // The pairs are where the case says: the third past the margin, the second under it.
  CHECK((U.col(1).normalized() - U.col(4).normalized()).norm() < margin);
  CHECK((U.col(2).normalized() - U.col(5).normalized()).norm() > margin);
  Eigen::MatrixXf dU;
  const double value = contrastiveLossGradient(U.cast<float>(), same, margin, weight, dU);
  CHECK(weight * value == Approx(loss(U)).epsilon(1e-5));
  REQUIRE(dU.rows() == 4);
  REQUIRE(dU.cols() == 6);
  for (int c = 0; c < 6; ++c)
    for (int r = 0; r < 4; ++r) {
      Eigen::MatrixXd a = U, b = U;
      a(r, c) += 1e-6, b(r, c) -= 1e-6;
      CHECK(dU(r, c) == Approx((loss(a) - loss(b)) / 2e-6).margin(1e-5));
    }
  CHECK(dU.col(2).norm() == 0.0f);  // past the margin: no gradient
  CHECK(dU.col(5).norm() == 0.0f);
  CHECK_THROWS_AS(contrastiveLossGradient(U.cast<float>(), {1, 0}, margin, weight, dU), std::invalid_argument);
}

TEST_CASE("head cosine loss: the factorized relation and semantic term, through the head, match finite differences",
          "[gradients][fields]") {
  // A 4 -> 6 -> 3 head on three columns, each with its own unit target and weight (a "none" pair weighs less).
  Mlp head({4, 6, 3}, 11u);
  Eigen::MatrixXf X(4, 3);
  X << 0.5f, -0.2f, 0.9f,  //
      0.1f, 0.8f, -0.4f,   //
      -0.7f, 0.3f, 0.2f,   //
      0.4f, -0.6f, 0.6f;
  Eigen::VectorXf t0(3), t1(3), t2(3);
  t0 << 1, 0, 0;
  t1 << 0.3f, -0.8f, 0.5f;
  t2 << -0.2f, 0.4f, 0.9f;
  t1.normalize(), t2.normalize();
  const std::vector<const Eigen::VectorXf*> targets{&t0, &t1, &t2};
  const std::vector<float> weights{1.0f, 0.25f, 2.0f};
  const float scale = 1.0f / 3.0f;
  Eigen::MatrixXf dX;
  const double value = headCosineLoss(head, X, targets, weights, scale, dX);
  const std::vector<float> grads = head.grads();
  // The same sum in double from the head's own forward.
  auto loss = [&](const Mlp& h, const Eigen::MatrixXf& x) {
    const Eigen::MatrixXd Y = h.apply(x).cast<double>();
    double sum = 0;
    for (int b = 0; b < 3; ++b) sum += weights[size_t(b)] * (1.0 - Y.col(b).dot(targets[size_t(b)]->cast<double>()) / Y.col(b).norm());
    return sum;
  };
  CHECK(value == Approx(loss(head, X)).epsilon(1e-5));
  REQUIRE(dX.rows() == 4);
  REQUIRE(dX.cols() == 3);
  const float h = 1e-3f;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 4; ++r) {
      Eigen::MatrixXf a = X, b = X;
      a(r, c) += h, b(r, c) -= h;
      CHECK(dX(r, c) == Approx(scale * (loss(head, a) - loss(head, b)) / (2 * h)).margin(2e-4));
    }
  REQUIRE(grads.size() == head.params().size());
  for (size_t k = 0; k < head.params().size(); k += 3) {
    Mlp a = head, b = head;
    a.params()[k] += h, b.params()[k] -= h;
    CHECK(grads[k] == Approx(scale * (loss(a, X) - loss(b, X)) / (2 * h)).margin(2e-4));
  }
  // The head's gradients start from zero on every call (not summed over calls).
  headCosineLoss(head, X, targets, weights, scale, dX);
  CHECK(head.grads() == grads);
  CHECK_THROWS_AS(headCosineLoss(head, X, {&t0}, weights, scale, dX), std::invalid_argument);
}

TEST_CASE("projected cosine loss: the conditioned designs' term, its gradients in the feature and the projection, match finite differences",
          "[gradients][fields]") {
  Eigen::MatrixXf P(3, 4);
  P << 0.6f, -0.1f, 0.3f, 0.2f,  //
      -0.4f, 0.5f, 0.1f, 0.7f,   //
      0.2f, 0.3f, -0.8f, 0.1f;
  Eigen::VectorXf r(4), t(3);
  r << 0.9f, -0.3f, 0.4f, 1.1f;
  t << 0.2f, 0.7f, -0.5f;
  t.normalize();
  const float w = 0.8f;
  auto loss = [&](const Eigen::MatrixXd& Pd, const Eigen::VectorXd& rd) {
    const Eigen::VectorXd z = Pd * rd;
    return w * (1.0 - z.dot(t.cast<double>()) / z.norm());
  };
  Eigen::VectorXf dz;
  Eigen::MatrixXf dProj = Eigen::MatrixXf::Constant(3, 4, 0.5f);  // added into, not overwritten
  const float c = projectedCosineLoss(P, r, t, -w, dz, dProj);
  const Eigen::MatrixXd Pd = P.cast<double>();
  const Eigen::VectorXd rd = r.cast<double>();
  CHECK(w * (1.0f - c) == Approx(loss(Pd, rd)).epsilon(1e-5));
  const Eigen::VectorXf dr = P.transpose() * dz;
  for (int k = 0; k < 4; ++k) {
    Eigen::VectorXd a = rd, b = rd;
    a[k] += 1e-6, b[k] -= 1e-6;
    CHECK(dr[k] == Approx((loss(Pd, a) - loss(Pd, b)) / 2e-6).margin(1e-5));
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) {
      Eigen::MatrixXd a = Pd, b = Pd;
      a(i, j) += 1e-6, b(i, j) -= 1e-6;
      CHECK(dProj(i, j) - 0.5f == Approx((loss(a, rd) - loss(b, rd)) / 2e-6).margin(1e-5));
    }
}
