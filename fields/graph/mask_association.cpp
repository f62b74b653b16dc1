#include "fields/graph/mask_association.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <unordered_map>

#include "engine/io/image_io.h"
#include "engine/raster/splat_rasterizer.h"
#include "fields/supervision/mask_io.h"
#include "fields/supervision/supervision_layout.h"

namespace splatrel {

namespace fs = std::filesystem;

MaskObservations observeMasks(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                              const std::vector<View>& views, const std::string& dataDir, float depthTolerance) {
  std::map<std::string, SupervisionFrame> frameOf;
  for (const auto& f : supervisionFrames(dataDir)) frameOf[f.stem] = f;
  MaskObservations obs;
  obs.gaussians = model.count;
  const auto& mean = model.group(ParamGroup::Means);
  SplatRasterizer raster(ctx, 0);
  GaussianDeviceArrays dev(ctx, "masks.");
  dev.upload(model);  // the C = 0 rasterizer reads no features
  for (const View& v : views) {
    auto it = frameOf.find(fs::path(v.imagePath).stem().string());
    if (it == frameOf.end() || it->second.maskPath.empty()) continue;
    const Image img = loadImage(it->second.imagePath);  // the masks are at the image's own resolution
    std::vector<MaskRegion> regions = loadMasks(it->second.maskPath, img.width, img.height);
    const std::vector<uint16_t> marks = compositeMarks(regions, img.width, img.height);
    std::map<uint16_t, int16_t> dense;  // the view's mark values -> 1..k
    for (uint16_t m : marks)
      if (m) dense.emplace(m, int16_t(0));
    if (dense.size() > 32767) throw std::runtime_error(it->second.maskPath + ": more than 32767 masks in one view");
    int16_t k = 0;
    for (auto& [m, d] : dense) d = ++k;
    const Camera& c = v.camera;
    raster.forward(c, dev, model.count, shDegree, background);
    const std::vector<float> rgbt = raster.readRgbT(), depth = raster.readDepth();
    std::vector<int16_t> of(model.count, -1);
    const float sx = float(img.width) / float(c.width), sy = float(img.height) / float(c.height);
    for (size_t i = 0; i < model.count; ++i) {
      const glm::vec4 x = c.viewmat * glm::vec4(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2], 1.0f);
      if (x.z <= 0.05f) continue;
      const float fx = c.fx * x.x / x.z + c.cx, fy = c.fy * x.y / x.z + c.cy;
      if (!(fx >= 0 && fy >= 0 && fx < float(c.width) && fy < float(c.height))) continue;
      const size_t p = size_t(fy) * size_t(c.width) + size_t(fx);
      const float alpha = 1.0f - rgbt[p * 4 + 3];
      if (alpha < 0.5f || std::abs(depth[p] / alpha - x.z) > 0.02f + depthTolerance * x.z) continue;
      const int mx = std::min(img.width - 1, int(fx * sx)), my = std::min(img.height - 1, int(fy * sy));
      const uint16_t m = marks[size_t(my) * size_t(img.width) + size_t(mx)];
      of[i] = m ? dense.at(m) : int16_t(0);
    }
    obs.maskOf.push_back(std::move(of));
    obs.masks.push_back(int(dense.size()));
    std::vector<uint16_t> original;
    for (const auto& [m, d] : dense) original.push_back(m);
    obs.markOf.push_back(std::move(original));
    obs.stems.push_back(it->first);
  }
  if (obs.maskOf.empty())
    throw std::runtime_error(dataDir + ": no training view has a mask file (masks/STEM.png or .json): the masks cannot be associated");
  return obs;
}

namespace {

// Global mask ids: view v's k-th mask is offset[v] + k - 1.
struct MaskIds {
  std::vector<uint32_t> offset, viewOf;
  uint32_t count = 0;
  explicit MaskIds(const std::vector<int>& masks) : offset(masks.size() + 1, 0) {
    for (size_t v = 0; v < masks.size(); ++v) {
      offset[v + 1] = offset[v] + uint32_t(masks[v]);
      for (int k = 0; k < masks[v]; ++k) viewOf.push_back(uint32_t(v));
    }
    count = offset.back();
  }
  uint32_t of(size_t view, int local) const { return offset[view] + uint32_t(local) - 1; }
};

// What the sampled Gaussians say of the masks: vis[a * V + w] = mask a's Gaussians visible in view w, shared[(a, b)]
// = Gaussians in both a and b (a < b), each Gaussian weighted by 1 / its sampling rate.
struct MaskOverlaps {
  struct Shared {
    float weight = 0;
    uint32_t count = 0;
  };
  std::vector<uint32_t> size;  // per mask: its Gaussians taking part
  std::vector<float> vis;
  std::unordered_map<uint64_t, Shared> shared;
};

// The rate is `samples` / the Gaussians taking part, raised for the Gaussians of small masks so that every mask has
// about `samplesPerMask` of them: evenly spaced samples alone leave a vase's or a lid's masks a handful of Gaussians
// each, too few to link them across views.
MaskOverlaps sampleOverlaps(const MaskObservations& obs, const MaskIds& ids, const std::vector<uint32_t>& taking,
                            const MaskAssociationOptions& o) {
  const size_t V = obs.maskOf.size();
  MaskOverlaps ov;
  ov.size.assign(ids.count, 0);
  for (uint32_t i : taking)
    for (size_t v = 0; v < V; ++v)
      if (obs.maskOf[v][i] > 0) ov.size[ids.of(v, obs.maskOf[v][i])]++;
  const double baseRate = std::min(1.0, double(std::max<size_t>(1, o.samples)) / double(taking.size()));
  ov.vis.assign(size_t(ids.count) * V, 0.0f);
  std::vector<std::pair<uint32_t, int>> seen;  // (view, local mask or 0) of one Gaussian
  for (size_t s = 0; s < taking.size(); ++s) {
    const uint32_t i = taking[s];
    double rate = baseRate;
    for (size_t v = 0; v < V && rate < 1.0; ++v)
      if (obs.maskOf[v][i] > 0) rate = std::max(rate, double(o.samplesPerMask) / double(ov.size[ids.of(v, obs.maskOf[v][i])]));
    rate = std::min(rate, 1.0);
    // A low-discrepancy sequence in the Gaussians' order: deterministic and evenly spread at every rate.
    const double u = std::fmod(double(s) * 0.6180339887498949, 1.0);
    if (!(u < rate)) continue;
    const float w = float(1.0 / rate);
    seen.clear();
    for (size_t v = 0; v < V; ++v)
      if (obs.maskOf[v][i] >= 0) seen.push_back({uint32_t(v), obs.maskOf[v][i]});
    for (const auto& [va, ma] : seen) {
      if (ma <= 0) continue;
      const uint32_t a = ids.of(va, ma);
      for (const auto& [vb, mb] : seen) {
        if (vb == va) continue;
        ov.vis[size_t(a) * V + vb] += w;
        if (mb > 0 && ids.of(vb, mb) > a) {
          MaskOverlaps::Shared& sh = ov.shared[(uint64_t(a) << 32) | ids.of(vb, mb)];
          sh.weight += w;
          sh.count++;
        }
      }
    }
  }
  return ov;
}

// Two masks are one object where each holds most of what the other's view sees of it (a mask of a cup and one of
// the table under it: the table's mask holds the cup's Gaussians, the cup's few of the table's, so they stay apart).
// Joined strongest first into components, each rooted at its smallest mask id, never two components that hold masks
// of one view: a view's masks are different objects. That stops the chains a single mask would start (a wall seen
// from behind, whose mask also holds the picture hanging on its other side). Returns each mask's parent (roots point
// at themselves).
std::vector<uint32_t> linkMasks(const MaskOverlaps& ov, const MaskIds& ids, size_t V, const MaskAssociationOptions& o) {
  struct Candidate {
    float strength;
    uint32_t a, b;
  };
  std::vector<Candidate> cand;
  for (const auto& [key, sh] : ov.shared) {
    const uint32_t a = uint32_t(key >> 32), b = uint32_t(key & 0xFFFFFFFFu);
    if (int(sh.count) < o.minShared) continue;
    if (double(sh.weight) < double(o.minOverlap) * double(std::min(ov.size[a], ov.size[b]))) continue;
    const double n = sh.weight, visA = ov.vis[size_t(a) * V + ids.viewOf[b]], visB = ov.vis[size_t(b) * V + ids.viewOf[a]];
    const float strength = float(std::min(n / std::max(visA, 1.0), n / std::max(visB, 1.0)));
    if (strength >= o.containment) cand.push_back({strength, a, b});
  }
  std::sort(cand.begin(), cand.end(), [](const Candidate& x, const Candidate& y) {
    return x.strength != y.strength ? x.strength > y.strength : (x.a != y.a ? x.a < y.a : x.b < y.b);
  });
  const uint32_t M = ids.count;
  std::vector<uint32_t> root(M);
  const size_t words = (V + 63) / 64;
  std::vector<uint64_t> viewsOf(size_t(M) * words, 0);  // per root: the views its masks come from
  for (uint32_t a = 0; a < M; ++a) root[a] = a, viewsOf[size_t(a) * words + ids.viewOf[a] / 64] |= uint64_t(1) << (ids.viewOf[a] % 64);
  auto find = [&](uint32_t x) {
    while (root[x] != x) x = root[x] = root[root[x]];
    return x;
  };
  for (const Candidate& c : cand) {
    const uint32_t ra = find(c.a), rb = find(c.b);
    if (ra == rb) continue;
    bool overlap = false;
    for (size_t w = 0; w < words && !overlap; ++w) overlap = (viewsOf[size_t(ra) * words + w] & viewsOf[size_t(rb) * words + w]) != 0;
    if (overlap) continue;
    const uint32_t to = std::min(ra, rb), from = std::max(ra, rb);
    root[from] = to;
    for (size_t w = 0; w < words; ++w) viewsOf[size_t(to) * words + w] |= viewsOf[size_t(from) * words + w];
  }
  return root;
}

}  // namespace

InstanceClusters associateMasks(const MaskObservations& obs, const std::vector<float>& opacity, const MaskAssociationOptions& o) {
  const size_t N = obs.gaussians, V = obs.maskOf.size();
  if (opacity.size() != N || obs.masks.size() != V)
    throw std::invalid_argument("associateMasks: observations and opacities differ in count");
  for (const auto& row : obs.maskOf)
    if (row.size() != N) throw std::invalid_argument("associateMasks: a view's observations are of another model");
  const MaskIds ids(obs.masks);
  InstanceClusters out;
  out.label.assign(N, -1);
  std::vector<uint32_t> taking;  // Gaussians taking part: opaque enough and inside some mask
  for (uint32_t i = 0; i < N; ++i) {
    if (!(opacity[i] >= o.minOpacity)) continue;
    bool in = false;
    for (size_t v = 0; v < V && !in; ++v) in = obs.maskOf[v][i] > 0;
    if (in) taking.push_back(i);
  }
  if (taking.empty() || ids.count == 0) return out;
  std::vector<uint32_t> root = linkMasks(sampleOverlaps(obs, ids, taking, o), ids, V, o);
  auto find = [&](uint32_t x) {
    while (root[x] != x) x = root[x] = root[root[x]];
    return x;
  };
  // Every Gaussian: the object most of its masks belong to (ties: the smallest root).
  std::map<uint32_t, std::vector<uint32_t>> members;
  std::vector<std::pair<uint32_t, int>> votes;
  for (uint32_t i : taking) {
    votes.clear();
    for (size_t v = 0; v < V; ++v) {
      const int m = obs.maskOf[v][i];
      if (m <= 0) continue;
      const uint32_t r = find(ids.of(v, m));
      auto it = std::find_if(votes.begin(), votes.end(), [&](const auto& x) { return x.first == r; });
      if (it == votes.end()) votes.push_back({r, 1});
      else it->second++;
    }
    uint32_t best = 0;
    int most = 0;
    for (const auto& [r, n] : votes)
      if (n > most || (n == most && r < best)) best = r, most = n;
    if (most >= o.minVotes) members[best].push_back(i);
  }
  out.modes = int(members.size());
  std::vector<std::vector<uint32_t>> kept;
  for (auto& [r, m] : members)  // in root order, so that the stable sort below breaks size ties the same way
    if (m.size() >= std::max<size_t>(1, o.minSize)) kept.push_back(std::move(m));
  std::stable_sort(kept.begin(), kept.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  for (size_t k = 0; k < kept.size(); ++k)
    for (uint32_t i : kept[k]) out.label[i] = int(k);
  out.members = std::move(kept);
  return out;
}

int joinFragments(const MaskObservations& obs, const std::vector<glm::vec3>& pos, const std::vector<int>& nearestClass,
                  InstanceClusters& cl, const MaskAssociationOptions& o) {
  const size_t K = cl.members.size(), V = obs.maskOf.size();
  if (o.fragmentGap < 0 || K < 2) return 0;
  if (pos.size() != obs.gaussians || nearestClass.size() != obs.gaussians)
    throw std::invalid_argument("joinFragments: positions, classes and observations differ in count");
  // Per object: its majority class and its box.
  std::vector<int> cls(K, -1);
  std::vector<glm::vec3> lo(K, glm::vec3(1e30f)), hi(K, glm::vec3(-1e30f));
  for (size_t k = 0; k < K; ++k) {
    std::map<int, size_t> n;
    for (uint32_t i : cl.members[k]) {
      n[nearestClass[i]]++;
      lo[k] = glm::min(lo[k], pos[i]);
      hi[k] = glm::max(hi[k], pos[i]);
    }
    size_t most = 0;
    for (const auto& [c, m] : n)
      if (m > most) most = m, cls[k] = c;
  }
  // apart[a * K + b]: some view puts a and b (each with at least minShared Gaussians in masks there) into different masks.
  std::vector<uint8_t> apart(K * K, 0);
  std::vector<std::map<int, int>> counts(K);
  std::vector<std::pair<size_t, int>> mainMask;
  for (size_t v = 0; v < V; ++v) {
    for (auto& c : counts) c.clear();
    for (size_t k = 0; k < K; ++k)
      for (uint32_t i : cl.members[k])
        if (obs.maskOf[v][i] > 0) counts[k][obs.maskOf[v][i]]++;
    mainMask.clear();
    for (size_t k = 0; k < K; ++k) {
      int best = 0, most = 0;
      for (const auto& [m, n] : counts[k])
        if (n > most) best = m, most = n;
      if (most >= o.minShared) mainMask.push_back({k, best});
    }
    for (const auto& [a, ma] : mainMask)
      for (const auto& [b, mb] : mainMask)
        if (ma != mb) apart[a * K + b] = 1;
  }
  struct Join {
    float gap;
    size_t a, b;
  };
  std::vector<Join> joins;
  for (size_t a = 0; a < K; ++a)
    for (size_t b = a + 1; b < K; ++b) {
      if (cls[a] != cls[b] || apart[a * K + b]) continue;
      const glm::vec3 d = glm::max(glm::vec3(0.0f), glm::max(lo[a] - hi[b], lo[b] - hi[a]));
      const glm::vec3 ea = hi[a] - lo[a], eb = hi[b] - lo[b];
      const float side = std::max({ea.x, ea.y, ea.z, eb.x, eb.y, eb.z});
      const float gap = glm::length(d);
      if (gap <= o.fragmentGap * side) joins.push_back({gap / std::max(side, 1e-12f), a, b});
    }
  std::stable_sort(joins.begin(), joins.end(), [](const Join& x, const Join& y) { return x.gap < y.gap; });
  std::vector<size_t> root(K);
  std::vector<std::vector<size_t>> parts(K);
  for (size_t k = 0; k < K; ++k) root[k] = k, parts[k] = {k};
  int made = 0;
  for (const Join& j : joins) {
    const size_t ra = root[j.a], rb = root[j.b];
    if (ra == rb) continue;
    bool conflict = false;
    for (size_t x : parts[ra])
      for (size_t y : parts[rb]) conflict = conflict || apart[x * K + y];
    if (conflict) continue;
    const size_t to = std::min(ra, rb), from = std::max(ra, rb);
    for (size_t x : parts[from]) root[x] = to, parts[to].push_back(x);
    parts[from].clear();
    ++made;
  }
  if (!made) return 0;
  std::vector<std::vector<uint32_t>> joined;
  for (size_t k = 0; k < K; ++k) {
    if (parts[k].empty()) continue;
    std::vector<uint32_t> m;
    for (size_t x : parts[k]) m.insert(m.end(), cl.members[x].begin(), cl.members[x].end());
    std::sort(m.begin(), m.end());
    joined.push_back(std::move(m));
  }
  std::stable_sort(joined.begin(), joined.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  std::fill(cl.label.begin(), cl.label.end(), -1);
  for (size_t k = 0; k < joined.size(); ++k)
    for (uint32_t i : joined[k]) cl.label[i] = int(k);
  cl.members = std::move(joined);
  return made;
}

}  // namespace splatrel
