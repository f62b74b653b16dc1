#include "engine/raster/reference_rasterizer.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "engine/raster/raster_layout.h"
#include "engine/raster/sh_basis.h"

namespace splatrel {

ReferenceParams ReferenceParams::fromModel(const GaussianModel& m) {
  ReferenceParams p;
  p.count = m.count;
  p.featureChannels = m.featureChannels;
  for (int g = 0; g < kParamGroups; ++g) p.data[g].assign(m.data[g].begin(), m.data[g].end());
  return p;
}

namespace {
void shBasis(const glm::dvec3& d, int degree, double Y[16]) { splatrel::shBasis(d.x, d.y, d.z, degree, Y); }
}  // namespace

RefSplat referenceProject(const Camera& cam, const ReferenceParams& p, size_t g, int degree) {
  RefSplat s;
  const auto& mv = p.data[int(ParamGroup::Means)];
  const auto& ls = p.data[int(ParamGroup::LogScales)];
  const auto& qv = p.data[int(ParamGroup::Quats)];
  glm::dvec3 m(mv[3 * g], mv[3 * g + 1], mv[3 * g + 2]);
  glm::dmat4 V(cam.viewmat);
  glm::dmat3 W(V);
  glm::dvec3 pc = W * m + glm::dvec3(V[3]);
  if (!(pc.z > double(gpu::NEAR_PLANE))) return s;
  s.depth = pc.z;
  double w = qv[4 * g], qx = qv[4 * g + 1], qy = qv[4 * g + 2], qz = qv[4 * g + 3];
  double n = std::sqrt(w * w + qx * qx + qy * qy + qz * qz);
  w /= n;
  qx /= n;
  qy /= n;
  qz /= n;
  glm::dmat3 R(1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + w * qz), 2 * (qx * qz - w * qy), 2 * (qx * qy - w * qz),
               1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + w * qx), 2 * (qx * qz + w * qy), 2 * (qy * qz - w * qx),
               1 - 2 * (qx * qx + qy * qy));
  glm::dvec3 sc(std::exp(ls[3 * g]), std::exp(ls[3 * g + 1]), std::exp(ls[3 * g + 2]));
  glm::dmat3 M(R[0] * sc.x, R[1] * sc.y, R[2] * sc.z);
  glm::dmat3 Sigma = M * glm::transpose(M);
  double fx = cam.fx, fy = cam.fy;
  double limx = double(gpu::FOV_CLAMP) * 0.5 * cam.width / fx, limy = double(gpu::FOV_CLAMP) * 0.5 * cam.height / fy;
  double z = pc.z;
  double tx = z * std::clamp(pc.x / z, -limx, limx), ty = z * std::clamp(pc.y / z, -limy, limy);
  glm::dvec3 wr0(W[0][0], W[1][0], W[2][0]), wr1(W[0][1], W[1][1], W[2][1]), wr2(W[0][2], W[1][2], W[2][2]);
  glm::dvec3 T0 = (fx / z) * wr0 - (fx * tx / (z * z)) * wr2;
  glm::dvec3 T1 = (fy / z) * wr1 - (fy * ty / (z * z)) * wr2;
  double a = glm::dot(T0, Sigma * T0) + double(gpu::LOW_PASS);
  double b = glm::dot(T0, Sigma * T1);
  double c = glm::dot(T1, Sigma * T1) + double(gpu::LOW_PASS);
  double det = a * c - b * b;
  if (!(det > 0)) return s;
  s.cov = glm::dvec3(a, b, c);
  s.A = c / det;
  s.B = -b / det;
  s.C = a / det;
  s.x = fx * pc.x / z + cam.cx;
  s.y = fy * pc.y / z + cam.cy;
  double mid = 0.5 * (a + c);
  double lambda = mid + std::sqrt(std::max(0.1, mid * mid - det));
  s.sigmaRadius = double(gpu::SIGMA_RADIUS) * std::sqrt(lambda);
  double radius = std::ceil(s.sigmaRadius);
  s.opacity = 1.0 / (1.0 + std::exp(-p.data[int(ParamGroup::OpacityLogits)][g]));
  if (!(s.opacity >= double(gpu::ALPHA_MIN))) return s;
  // Support box: the 3-sigma square cut by the box of the ellipse where alpha >= 1/255 (one pixel of margin), as in
  // ProjectFwd; a pixel outside it gets nothing from this splat, whatever the tiling.
  double level = 2.0 * std::log(s.opacity / double(gpu::ALPHA_MIN));
  s.extX = std::min(radius, std::sqrt(level * a) + 1.0);
  s.extY = std::min(radius, std::sqrt(level * c) + 1.0);
  if (s.x + s.extX < 0 || s.x - s.extX > cam.width || s.y + s.extY < 0 || s.y - s.extY > cam.height) return s;
  glm::dvec3 dir = glm::normalize(m + glm::transpose(W) * glm::dvec3(V[3]));  // from the camera center -W^T t
  double Y[16];
  shBasis(dir, degree, Y);
  const auto& sh = p.data[int(ParamGroup::ShCoeffs)];
  glm::dvec3 rgb(0.5);
  int nk = (degree + 1) * (degree + 1);
  for (int k = 0; k < nk; ++k) {
    size_t o = (g * GaussianModel::kShSlots + k) * 3;
    rgb += Y[k] * glm::dvec3(sh[o], sh[o + 1], sh[o + 2]);
  }
  s.rgb = glm::max(rgb, glm::dvec3(0.0));
  s.visible = true;
  return s;
}

ReferenceImage referenceRender(const Camera& cam, const ReferenceParams& p, int shDegree, const glm::dvec3& bg) {
  const size_t P = size_t(cam.width) * cam.height;
  const uint32_t C = p.featureChannels;
  ReferenceImage img;
  img.rgb.assign(P * 3, 0.0);
  img.alpha.assign(P, 0.0);
  img.depth.assign(P, 0.0);
  img.features.assign(P * C, 0.0);
  std::vector<RefSplat> splats(p.count);
  for (size_t g = 0; g < p.count; ++g) splats[g] = referenceProject(cam, p, g, shDegree);
  std::vector<size_t> order(p.count);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    double da = splats[a].visible ? splats[a].depth : INFINITY, db = splats[b].visible ? splats[b].depth : INFINITY;
    return da < db;
  });
  const auto& feats = p.data[int(ParamGroup::Features)];
  for (int py = 0; py < cam.height; ++py)
    for (int px = 0; px < cam.width; ++px) {
      double cxp = px + 0.5, cyp = py + 0.5;
      double T = 1.0, D = 0.0;
      glm::dvec3 Cc(0.0);
      std::vector<double> F(C, 0.0);
      for (size_t g : order) {
        const RefSplat& s = splats[g];
        if (!s.visible) continue;
        double dx = s.x - cxp, dy = s.y - cyp;
        if (std::abs(dx) > s.extX || std::abs(dy) > s.extY) continue;
        double power = -0.5 * (s.A * dx * dx + s.C * dy * dy) - s.B * dx * dy;
        if (power > 0) continue;
        double alpha = std::min(double(gpu::ALPHA_MAX), s.opacity * std::exp(power));
        if (alpha < double(gpu::ALPHA_MIN)) continue;
        double nextT = T * (1 - alpha);
        if (nextT < double(gpu::T_MIN)) break;
        double w = alpha * T;
        Cc += w * s.rgb;
        D += w * s.depth;
        for (uint32_t c = 0; c < C; ++c) F[c] += w * feats[g * C + c];
        T = nextT;
      }
      size_t pi = size_t(py) * cam.width + px;
      for (int k = 0; k < 3; ++k) img.rgb[pi * 3 + k] = Cc[k] + T * bg[k];
      img.alpha[pi] = 1 - T;
      img.depth[pi] = D;
      for (uint32_t c = 0; c < C; ++c) img.features[pi * C + c] = F[c];
    }
  return img;
}

}  // namespace splatrel
