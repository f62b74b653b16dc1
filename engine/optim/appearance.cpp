#include "engine/optim/appearance.h"

#include "engine/raster/sh_basis.h"

#include <glm/glm.hpp>

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace splatrel {

namespace {
const float kIdentity[ViewAppearance::kParams] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
}

ViewAppearance::ViewAppearance(size_t views, double lr, double identityWeight)
    : params_(views, std::vector<float>(kIdentity, kIdentity + kParams)),
      adam_(views, VectorAdam(kParams)),
      lr_(lr),
      identityWeight_(identityWeight) {}

std::vector<float> ViewAppearance::apply(size_t view, const std::vector<float>& rgb) const {
  const float* q = params_.at(view).data();
  std::vector<float> out(rgb.size());
  for (size_t p = 0; p + 2 < rgb.size(); p += 3)
    for (int r = 0; r < 3; ++r) out[p + r] = q[3 * r] * rgb[p] + q[3 * r + 1] * rgb[p + 1] + q[3 * r + 2] * rgb[p + 2] + q[9 + r];
  return out;
}

std::vector<float> ViewAppearance::backward(size_t view, const std::vector<float>& rgb, const std::vector<float>& gradOut,
                                            std::vector<float>& gradParams) const {
  const float* q = params_.at(view).data();
  std::vector<float> gradIn(rgb.size());
  double g[kParams] = {};  // summed in double: the same bits for the same image, whatever its size
  for (size_t p = 0; p + 2 < rgb.size(); p += 3) {
    const float* go = &gradOut[p];
    for (int c = 0; c < 3; ++c) gradIn[p + c] = q[c] * go[0] + q[3 + c] * go[1] + q[6 + c] * go[2];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) g[3 * r + c] += double(go[r]) * rgb[p + c];
      g[9 + r] += go[r];
    }
  }
  gradParams.assign(kParams, 0.0f);
  for (int k = 0; k < kParams; ++k) gradParams[size_t(k)] = float(g[k] + 2 * identityWeight_ * (q[k] - kIdentity[k]));
  return gradIn;
}

double ViewAppearance::penalty(size_t view) const {
  double s = 0;
  for (int k = 0; k < kParams; ++k) s += double(params_.at(view)[size_t(k)] - kIdentity[k]) * (params_.at(view)[size_t(k)] - kIdentity[k]);
  return identityWeight_ * s;
}

std::vector<float> ViewAppearance::step(size_t view, const std::vector<float>& rgb, const std::vector<float>& gradOut) {
  std::vector<float> gp;
  std::vector<float> gradIn = backward(view, rgb, gradOut, gp);
  adam_.at(view).step(params_[view], gp, lr_);
  return gradIn;
}

bool ViewAppearance::recenter(GaussianModel& model) {
  if (params_.empty()) return false;
  double mean[kParams] = {};
  for (const auto& q : params_)
    for (int k = 0; k < kParams; ++k) mean[k] += q[size_t(k)];
  for (double& m : mean) m /= double(params_.size());
  glm::dmat3 A;  // glm is column-major: A[c][r]
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A[c][r] = mean[3 * r + c];
  const glm::dvec3 b(mean[9], mean[10], mean[11]);
  if (!(std::abs(glm::determinant(A)) > 1e-3)) return false;
  const glm::dmat3 inv = glm::inverse(A);
  for (auto& q : params_) {
    glm::dmat3 Av;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Av[c][r] = q[size_t(3 * r + c)];
    const glm::dmat3 An = Av * inv;
    const glm::dvec3 bn = glm::dvec3(q[9], q[10], q[11]) - An * b;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) q[size_t(3 * r + c)] = float(An[c][r]);
      q[size_t(9 + r)] = float(bn[r]);
    }
  }
  // color = C0 sh_0 + sum_k Y_k sh_k + 0.5: every coefficient takes A, the constant term also A 0.5 + b - 0.5.
  auto& sh = model.group(ParamGroup::ShCoeffs);
  const glm::dvec3 offset = (A * glm::dvec3(0.5) + b - glm::dvec3(0.5)) / ShConstants::C0;
  for (size_t i = 0; i < model.count; ++i)
    for (int k = 0; k < GaussianModel::kShSlots; ++k) {
      float* s = &sh[(i * GaussianModel::kShSlots + size_t(k)) * 3];
      glm::dvec3 v = A * glm::dvec3(s[0], s[1], s[2]);
      if (k == 0) v += offset;
      for (int ch = 0; ch < 3; ++ch) s[ch] = float(v[ch]);
    }
  return true;
}

std::string ViewAppearance::save() const {
  std::string out;
  const uint64_t n = params_.size();
  out.append(reinterpret_cast<const char*>(&n), 8);
  for (size_t v = 0; v < params_.size(); ++v) {
    out.append(reinterpret_cast<const char*>(params_[v].data()), kParams * 4);
    adam_[v].save(out);
  }
  return out;
}

void ViewAppearance::load(const std::string& b, const std::string& where) {
  ByteReader in(b, where);
  const uint64_t n = in.scalar<uint64_t>("the appearance state's view count");
  if (n != params_.size())
    throw std::runtime_error(where + ": the appearance state has " + std::to_string(n) + " views, the run trains " +
                             std::to_string(params_.size()));
  const size_t per = kParams * 4 + 8 + 2 * kParams * 4;
  if (b.size() != 8 + n * per) throw std::runtime_error(where + ": the appearance state's length does not match its view count");
  for (size_t v = 0; v < params_.size(); ++v) {
    in.into(params_[v].data(), kParams, "the appearance of view " + std::to_string(v));
    adam_[v].load(in);
    for (float x : params_[v])
      if (!std::isfinite(x)) throw std::runtime_error(where + ": the appearance of view " + std::to_string(v) + " is not finite");
  }
}

}  // namespace splatrel
