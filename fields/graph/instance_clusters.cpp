#include "fields/graph/instance_clusters.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <unordered_map>

namespace splatrel {

namespace {
// A uniform grid over points: cell -> the point ids in it, ascending.
class PointGrid {
 public:
  PointGrid(const std::vector<glm::vec3>& p, const std::vector<uint8_t>& use, float cell) : p_(p), cell_(cell) {
    for (uint32_t i = 0; i < p.size(); ++i)
      if (use[i]) cells_[key(cellOf(p[i]))].push_back(i);
  }
  glm::ivec3 cellOf(const glm::vec3& x) const { return glm::ivec3(glm::floor(x / cell_)); }
  // Calls f(j) for every point of the 3 x 3 x 3 cells around x, cell by cell in a fixed order.
  template <class F> void around(const glm::vec3& x, F f) const {
    const glm::ivec3 c = cellOf(x);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = cells_.find(key(c + glm::ivec3(dx, dy, dz)));
          if (it != cells_.end())
            for (uint32_t j : it->second) f(j);
        }
  }

 private:
  static uint64_t key(const glm::ivec3& c) {
    return (uint64_t(uint32_t(c.x) & 0x1FFFFF) << 42) | (uint64_t(uint32_t(c.y) & 0x1FFFFF) << 21) | uint64_t(uint32_t(c.z) & 0x1FFFFF);
  }
  const std::vector<glm::vec3>& p_;
  float cell_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};
}  // namespace

float medianNearestDistance(const std::vector<glm::vec3>& p, const std::vector<uint8_t>& use, size_t samples) {
  std::vector<uint32_t> ids;
  for (uint32_t i = 0; i < p.size(); ++i)
    if (use[i]) ids.push_back(i);
  if (ids.size() < 2) return 0.0f;
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (uint32_t i : ids) lo = glm::min(lo, p[i]), hi = glm::max(hi, p[i]);
  const glm::vec3 ext = glm::max(hi - lo, glm::vec3(1e-6f));
  // The spacing of the points spread through the box: points on surfaces lie closer, so most nearest neighbours
  // are within one cell and the 27 cells around a point hold them.
  const float h = std::max(1e-6f, std::cbrt(ext.x * ext.y * ext.z / float(ids.size())));
  PointGrid grid(p, use, h);
  std::vector<float> d;
  const size_t step = std::max<size_t>(1, ids.size() / std::max<size_t>(1, samples));
  for (size_t k = 0; k < ids.size(); k += step) {
    const uint32_t i = ids[k];
    float best = 2.0f * h;  // censored: nothing within the cells around
    grid.around(p[i], [&](uint32_t j) {  // exact duplicates (copies of a Gaussian) left out
      const float d = glm::length(p[j] - p[i]);
      if (j != i && d > 0.0f) best = std::min(best, d);
    });
    d.push_back(best);
  }
  std::nth_element(d.begin(), d.begin() + long(d.size() / 2), d.end());
  return d[d.size() / 2];
}

InstanceClusters clusterInstances(const std::vector<glm::vec3>& p, const Eigen::MatrixXf& e, const std::vector<float>& opacity,
                                  const ClusterOptions& o, const std::vector<int>* classes) {
  const size_t N = p.size();
  if (size_t(e.cols()) != N || opacity.size() != N || (classes && classes->size() != N))
    throw std::invalid_argument("clusterInstances: positions, embeddings, opacities and classes differ in count");
  std::vector<uint8_t> use(N);
  for (size_t i = 0; i < N; ++i) use[i] = opacity[i] >= o.minOpacity && std::isfinite(p[i].x + p[i].y + p[i].z) && e.col(Eigen::Index(i)).allFinite() ? 1 : 0;
  InstanceClusters out;
  out.label.assign(N, -1);
  out.radius = o.radius > 0 ? o.radius : o.radiusFactor * medianNearestDistance(p, use);
  std::vector<uint32_t> ids;
  for (uint32_t i = 0; i < N; ++i)
    if (use[i]) ids.push_back(i);
  if (out.radius <= 0 || ids.empty()) return out;
  const float tau = o.embeddingDistance, tau2 = tau * tau;
  // 1. Modes of the embeddings, in rounds: samples by density (samples within tau / 2) high to low; a sample
  // farther than tau from every center so far opens a center, the mean of its samples within tau / 2. Each round
  // samples only the Gaussians no center has within tau yet, so small objects (few Gaussians, embeddings of their
  // own) get modes once the large ones are taken.
  std::vector<Eigen::VectorXf> centers;
  const float cosHalf = 1.0f - 0.125f * tau2;  // |a - b| <= tau / 2 for unit vectors
  const float cosTau = 1.0f - 0.5f * tau2;     // |a - b| <= tau
  std::vector<uint32_t> rest = ids;
  for (int round = 0; round < o.rounds && rest.size() >= size_t(o.minPoints); ++round) {
    const size_t step = std::max<size_t>(1, rest.size() / std::max<size_t>(1, o.samples));
    std::vector<uint32_t> sample;
    for (size_t k = 0; k < rest.size(); k += step) sample.push_back(rest[k]);
    const Eigen::Index S = Eigen::Index(sample.size());
    Eigen::MatrixXf X(e.rows(), S);
    for (Eigen::Index k = 0; k < S; ++k) X.col(k) = e.col(Eigen::Index(sample[size_t(k)]));
    const Eigen::MatrixXf G = X.transpose() * X;  // cosines: |a - b|^2 = 2 - 2 cos
    std::vector<int> density(static_cast<size_t>(S), 0);
    for (Eigen::Index a = 0; a < S; ++a)
      for (Eigen::Index b = 0; b < S; ++b) density[size_t(a)] += G(a, b) >= cosHalf;
    std::vector<Eigen::Index> order(static_cast<size_t>(S));
    for (Eigen::Index k = 0; k < S; ++k) order[size_t(k)] = k;
    std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return density[size_t(a)] > density[size_t(b)]; });
    const size_t before = centers.size();
    for (Eigen::Index a : order) {
      if (density[size_t(a)] < o.minPoints) break;
      bool near = false;
      for (const auto& c : centers) near = near || c.dot(X.col(a)) >= cosTau;
      if (near) continue;
      Eigen::VectorXf c = Eigen::VectorXf::Zero(e.rows());
      for (Eigen::Index b = 0; b < S; ++b)
        if (G(a, b) >= cosHalf) c += X.col(b);
      centers.push_back(c / std::max(c.norm(), 1e-8f));
    }
    if (centers.size() == before) break;
    std::vector<uint32_t> left;
    for (uint32_t i : rest) {
      bool near = false;
      for (size_t c = before; c < centers.size() && !near; ++c) near = centers[c].dot(e.col(Eigen::Index(i))) >= cosTau;
      if (!near) left.push_back(i);
    }
    rest.swap(left);
  }
  if (centers.empty()) return out;
  // 2. Every Gaussian to its nearest center within tau.
  Eigen::MatrixXf Cm(e.rows(), Eigen::Index(centers.size()));
  for (size_t c = 0; c < centers.size(); ++c) Cm.col(Eigen::Index(c)) = centers[c];
  std::vector<int> mode(N, -1);
  for (uint32_t i : ids) {
    Eigen::Index best;
    const float cosv = (Cm.transpose() * e.col(Eigen::Index(i))).maxCoeff(&best);
    if (cosv >= cosTau) mode[i] = int(best);
  }
  // 3. Each mode split into its spatially connected parts (neighbours within the radius), small parts dropped.
  std::vector<uint8_t> inMode(N, 0);
  for (uint32_t i : ids) inMode[i] = mode[i] >= 0;
  const PointGrid grid(p, inMode, out.radius);
  const float r2 = out.radius * out.radius;
  std::vector<int> part(N, -1);
  std::vector<std::vector<uint32_t>> parts;
  std::vector<uint32_t> stack;
  for (uint32_t i : ids) {
    if (mode[i] < 0 || part[i] >= 0) continue;
    const int id = int(parts.size());
    parts.emplace_back();
    part[i] = id;
    stack.assign(1, i);
    while (!stack.empty()) {
      const uint32_t j = stack.back();
      stack.pop_back();
      parts.back().push_back(j);
      grid.around(p[j], [&](uint32_t k) {
        if (part[k] >= 0 || mode[k] != mode[j] || (classes && (*classes)[k] != (*classes)[j])) return;
        const glm::vec3 d = p[k] - p[j];
        if (glm::dot(d, d) <= r2) part[k] = id, stack.push_back(k);
      });
    }
  }
  // 4. Fragments joined: adjacent parts (Gaussians within the radius) of the same majority class whose mean
  // embeddings lie within tau / 2 are one instance (a class flicker at a border, or two modes of one object).
  if (o.mergeFragments && parts.size() > 1) {
    const size_t P = parts.size();
    std::vector<Eigen::VectorXf> meanE(P, Eigen::VectorXf::Zero(e.rows()));
    std::vector<int> majority(P, -1);
    for (size_t c = 0; c < P; ++c) {
      std::map<int, size_t> votes;
      for (uint32_t i : parts[c]) {
        meanE[c] += e.col(Eigen::Index(i));
        if (classes) votes[(*classes)[i]]++;
      }
      meanE[c] /= std::max(meanE[c].norm(), 1e-8f);
      size_t best = 0;
      for (const auto& [cls, n] : votes)
        if (n > best) best = n, majority[c] = cls;
    }
    std::vector<size_t> root(P);
    for (size_t c = 0; c < P; ++c) root[c] = c;
    auto find = [&](size_t x) {
      while (root[x] != x) x = root[x] = root[root[x]];
      return x;
    };
    std::set<std::pair<size_t, size_t>> tried;
    const PointGrid all(p, inMode, out.radius);
    for (size_t c = 0; c < P; ++c)
      for (uint32_t j : parts[c])
        all.around(p[j], [&](uint32_t k) {
          const int d = part[k];
          if (d < 0 || size_t(d) <= c) return;
          const glm::vec3 v = p[k] - p[j];
          if (glm::dot(v, v) > r2 || !tried.insert({c, size_t(d)}).second) return;
          if (majority[c] == majority[size_t(d)] && (meanE[c] - meanE[size_t(d)]).norm() <= 0.5f * tau) {
            const size_t a = find(c), b = find(size_t(d));
            if (a != b) root[std::max(a, b)] = std::min(a, b);
          }
        });
    std::vector<std::vector<uint32_t>> merged(P);
    for (size_t c = 0; c < P; ++c) {
      auto& to = merged[find(c)];
      to.insert(to.end(), parts[c].begin(), parts[c].end());
    }
    parts.clear();
    for (auto& m : merged)
      if (!m.empty()) parts.push_back(std::move(m));
  }
  std::vector<size_t> keep;
  for (size_t c = 0; c < parts.size(); ++c)
    if (parts[c].size() >= std::max<size_t>(1, o.minSize)) {
      std::sort(parts[c].begin(), parts[c].end());
      keep.push_back(c);
    }
  std::stable_sort(keep.begin(), keep.end(), [&](size_t a, size_t b) { return parts[a].size() > parts[b].size(); });
  for (size_t k = 0; k < keep.size(); ++k) {
    for (uint32_t i : parts[keep[k]]) out.label[i] = int(k);
    out.members.push_back(std::move(parts[keep[k]]));
  }
  out.modes = int(centers.size());
  return out;
}

}  // namespace splatrel
