#include "fields/graph/instance_clusters.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <unordered_map>
#include <cstdio>
#include <cstdlib>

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
  template <class F>
  void around(const glm::vec3& x, F f) const {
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

// The most frequent of `classes` over `members` (the smallest on ties); -1 without classes.
int majorityClass(const std::vector<uint32_t>& members, const std::vector<int>* classes) {
  if (!classes) return -1;
  std::map<int, size_t> votes;
  for (uint32_t i : members) votes[(*classes)[i]]++;
  int best = -1;
  size_t most = 0;
  for (const auto& [cls, n] : votes)
    if (n > most) most = n, best = cls;
  return best;
}

// The unit mean of the members' embeddings.
Eigen::VectorXf meanEmbedding(const Eigen::MatrixXf& e, const std::vector<uint32_t>& members) {
  Eigen::VectorXf m = Eigen::VectorXf::Zero(e.rows());
  for (uint32_t i : members) m += e.col(Eigen::Index(i));
  return m / std::max(m.norm(), 1e-8f);
}

}  // namespace

size_t refineByClass(const std::vector<glm::vec3>& p, const std::vector<int>& classes, InstanceClusters& c, const Eigen::MatrixXf* sc,
                     float minGap) {
  const size_t N = p.size();
  if (classes.size() != N || c.label.size() != N)
    throw std::invalid_argument("refineByClass: positions, classes and labels differ in count");
  const size_t K = c.members.size();
  if (K < 2 || c.radius <= 0) return 0;
  std::vector<int> majority(K);
  for (size_t k = 0; k < K; ++k) majority[k] = majorityClass(c.members[k], &classes);
  std::vector<uint8_t> use(N, 0);
  for (size_t i = 0; i < N; ++i) use[i] = c.label[i] >= 0;
  const PointGrid grid(p, use, c.radius);
  const float r2 = c.radius * c.radius;
  std::vector<int> label = c.label;
  size_t moved = 0;
  for (uint32_t i = 0; i < N; ++i) {
    const int k = c.label[i];
    if (k < 0 || classes[i] == majority[size_t(k)]) continue;
    if (sc && (*sc)(classes[i], Eigen::Index(i)) - (*sc)(majority[size_t(k)], Eigen::Index(i)) < minGap) continue;
    float best = r2;
    int to = -1;
    grid.around(p[i], [&](uint32_t j) {
      const int d = c.label[j];
      if (d == k || majority[size_t(d)] != classes[i]) return;
      const glm::vec3 v = p[j] - p[i];
      const float dd = glm::dot(v, v);
      if (dd <= best && (to < 0 || dd < best || d < to)) best = dd, to = d;
    });
    if (to >= 0) label[i] = to, ++moved;
  }
  std::vector<std::vector<uint32_t>> members(K);
  for (uint32_t i = 0; i < N; ++i)
    if (label[i] >= 0) members[size_t(label[i])].push_back(i);
  std::vector<size_t> order;
  for (size_t k = 0; k < K; ++k)
    if (!members[k].empty()) order.push_back(k);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return members[a].size() > members[b].size(); });
  c.members.clear();
  c.label.assign(N, -1);
  for (size_t k = 0; k < order.size(); ++k) {
    for (uint32_t i : members[order[k]]) c.label[i] = int(k);
    c.members.push_back(std::move(members[order[k]]));
  }
  return moved;
}

float distanceToArc(const Eigen::VectorXf& p, const Eigen::VectorXf& a, const Eigen::VectorXf& b) {
  const float g = a.dot(b), pa = p.dot(a), pb = p.dot(b), det = 1.0f - g * g;
  const float ends = std::min((p - a).norm(), (p - b).norm());
  if (det < 1e-6f) return ends;                                  // a and b (anti)parallel: no arc between them
  const float x = (pa - g * pb) / det, y = (pb - g * pa) / det;  // p's projection on span(a, b) = x a + y b
  if (x < 0 || y < 0) return ends;
  const Eigen::VectorXf m = x * a + y * b;
  const float n = m.norm();
  return n > 1e-8f ? std::min(ends, (p - m / n).norm()) : ends;
}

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
    float best = 2.0f * h;               // censored: nothing within the cells around
    grid.around(p[i], [&](uint32_t j) {  // exact duplicates (copies of a Gaussian) left out
      const float d = glm::length(p[j] - p[i]);
      if (j != i && d > 0.0f) best = std::min(best, d);
    });
    d.push_back(best);
  }
  std::nth_element(d.begin(), d.begin() + long(d.size() / 2), d.end());
  return d[d.size() / 2];
}

float clusterRadius(const std::vector<glm::vec3>& p, const std::vector<float>& opacity, const ClusterOptions& o) {
  if (o.radius > 0) return o.radius;
  std::vector<uint8_t> use(p.size());
  for (size_t i = 0; i < p.size(); ++i) use[i] = opacity[i] >= o.minOpacity && std::isfinite(p[i].x + p[i].y + p[i].z) ? 1 : 0;
  return o.radiusFactor * medianNearestDistance(p, use);
}

namespace {
// The clustering's state between its steps: the usable Gaussians, their modes and their spatial parts.
struct ClusterWork {
  const std::vector<glm::vec3>& p;
  const Eigen::MatrixXf& e;
  const ClusterOptions& o;
  const std::vector<int>* classes;
  std::vector<uint32_t> ids;  // usable Gaussians
  float radius = 0;
  std::vector<Eigen::VectorXf> centers;
  std::vector<int> mode, part;
  std::vector<uint8_t> inMode;
  std::vector<std::vector<uint32_t>> parts;

  // 1. Modes of the embeddings, in rounds: samples by density (samples within tau / 2) high to low; a sample
  // farther than tau from every center so far opens a center, the mean of its samples within tau / 2. Each round
  // samples only the Gaussians no center has within tau yet, so small objects (few Gaussians, embeddings of their
  // own) get modes once the large ones are taken.
  void findModes() {
    const float tau = o.embeddingDistance, tau2 = tau * tau;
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
  }

  // 2. Every Gaussian to its nearest center within tau.
  void assignModes() {
    const float tau = o.embeddingDistance, cosTau = 1.0f - 0.5f * tau * tau;
    Eigen::MatrixXf Cm(e.rows(), Eigen::Index(centers.size()));
    for (size_t c = 0; c < centers.size(); ++c) Cm.col(Eigen::Index(c)) = centers[c];
    mode.assign(p.size(), -1);
    for (uint32_t i : ids) {
      Eigen::Index best;
      const float cosv = (Cm.transpose() * e.col(Eigen::Index(i))).maxCoeff(&best);
      if (cosv >= cosTau) mode[i] = int(best);
    }
  }

  // 3. Each mode split into its spatially connected parts (neighbours within the radius), small parts dropped.
  void splitInSpace() {
    const size_t N = p.size();
    inMode.assign(N, 0);
    for (uint32_t i : ids) inMode[i] = mode[i] >= 0;
    const PointGrid grid(p, inMode, radius);
    const float r2 = radius * radius;
    part.assign(N, -1);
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
  }

  // 4. Fragments joined: adjacent parts (Gaussians within the radius) of the same majority class whose mean
  // embeddings lie within tau / 2 are one instance (a class flicker at a border, or two modes of one object).
  void joinFragments() {
    const float tau = o.embeddingDistance, r2 = radius * radius;
    if (o.mergeFragments && parts.size() > 1) {
      const size_t P = parts.size();
      std::vector<Eigen::VectorXf> meanE(P);
      std::vector<int> majority(P);
      for (size_t c = 0; c < P; ++c) meanE[c] = meanEmbedding(e, parts[c]), majority[c] = majorityClass(parts[c], classes);
      std::vector<size_t> root(P);
      for (size_t c = 0; c < P; ++c) root[c] = c;
      auto find = [&](size_t x) {
        while (root[x] != x) x = root[x] = root[root[x]];
        return x;
      };
      std::set<std::pair<size_t, size_t>> tried;
      const PointGrid all(p, inMode, radius);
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
  }

  // 5. Border fragments absorbed: where two instances meet, the rendered features mix, and a strip of Gaussians
  // between them can form a mode of its own whose embedding lies between theirs (a ring of floor around a pot
  // labelled plant). A part smaller than two parts it touches whose mean embedding lies within mixDistance of the
  // arc between theirs (the mixtures of the two) is such a strip. A small object has an embedding of its own, pushed
  // away from every other mask's in training, and stays.
  void absorbBorders() {
    const size_t N = p.size();
    const float r2 = radius * radius;
    if (o.mixDistance > 0 && parts.size() > 2) {
      const size_t P = parts.size();
      std::vector<Eigen::VectorXf> meanE(P);
      std::vector<int> partOf(N, -1), majority(P);
      for (size_t c = 0; c < P; ++c) {
        meanE[c] = meanEmbedding(e, parts[c]), majority[c] = majorityClass(parts[c], classes);
        for (uint32_t i : parts[c]) partOf[i] = int(c);
      }
      std::vector<std::set<size_t>> touch(P);
      const PointGrid all(p, inMode, radius);
      for (size_t c = 0; c < P; ++c)
        for (uint32_t j : parts[c])
          all.around(p[j], [&](uint32_t k) {
            const int d = partOf[k];
            if (d < 0 || size_t(d) == c || touch[c].count(size_t(d))) return;
            const glm::vec3 v = p[k] - p[j];
            if (glm::dot(v, v) <= r2) touch[c].insert(size_t(d)), touch[size_t(d)].insert(c);
          });
      // Smallest first; each Gaussian of a fragment goes to the nearer of its pair by its own embedding (a strip
      // of table around a keyboard is table, whatever the strip's mean says).
      std::vector<size_t> order(P);
      std::vector<std::pair<size_t, size_t>> between(P);
      for (size_t c = 0; c < P; ++c) order[c] = c, between[c] = {c, c};
      std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return parts[a].size() < parts[b].size(); });
      auto home = [&](uint32_t i, size_t c) {  // each step goes to a larger part: it ends
        while (between[c].first != c) {
          const auto [a, b] = between[c];
          c = (e.col(Eigen::Index(i)) - meanE[a]).norm() <= (e.col(Eigen::Index(i)) - meanE[b]).norm() ? a : b;
        }
        return c;
      };
      for (size_t c : order) {
        float best = 1e30f;
        for (size_t a : touch[c])
          for (size_t b : touch[c]) {
            if (a >= b || parts[a].size() <= parts[c].size() || parts[b].size() <= parts[c].size()) continue;
            // Between the two: nearer the arc's inside than either end (a part near one neighbour only is not a
            // mixture), and, with classes, of the class of one of them (a mouse split off its table stays).
            const float d = distanceToArc(meanE[c], meanE[a], meanE[b]);
            const float ends = std::min((meanE[c] - meanE[a]).norm(), (meanE[c] - meanE[b]).norm());
            if (d > o.mixDistance || d >= best || d >= ends - 1e-6f) continue;
            if (classes && majority[c] != majority[a] && majority[c] != majority[b]) continue;
            best = d, between[c] = {a, b};
          }
      }
      std::vector<std::vector<uint32_t>> merged(P);
      for (size_t c = 0; c < P; ++c)
        for (uint32_t i : parts[c]) merged[home(i, c)].push_back(i);
      parts.clear();
      for (auto& m : merged)
        if (!m.empty()) parts.push_back(std::move(m));
    }
  }
};
}  // namespace

InstanceClusters clusterInstances(const std::vector<glm::vec3>& p, const Eigen::MatrixXf& e, const std::vector<float>& opacity,
                                  const ClusterOptions& o, const std::vector<int>* classes) {
  const size_t N = p.size();
  if (size_t(e.cols()) != N || opacity.size() != N || (classes && classes->size() != N))
    throw std::invalid_argument("clusterInstances: positions, embeddings, opacities and classes differ in count");
  std::vector<uint8_t> use(N);
  for (size_t i = 0; i < N; ++i)
    use[i] = opacity[i] >= o.minOpacity && std::isfinite(p[i].x + p[i].y + p[i].z) && e.col(Eigen::Index(i)).allFinite() ? 1 : 0;
  InstanceClusters out;
  out.label.assign(N, -1);
  out.radius = o.radius > 0 ? o.radius : o.radiusFactor * medianNearestDistance(p, use);
  ClusterWork w{p, e, o, classes, {}, out.radius, {}, {}, {}, {}, {}};
  for (uint32_t i = 0; i < N; ++i)
    if (use[i]) w.ids.push_back(i);
  if (out.radius <= 0 || w.ids.empty()) return out;
  w.findModes();
  if (w.centers.empty()) return out;
  w.assignModes();
  w.splitInSpace();
  w.joinFragments();
  w.absorbBorders();
  auto& parts = w.parts;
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
  out.modes = int(w.centers.size());
  return out;
}

}  // namespace splatrel
