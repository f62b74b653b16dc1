#include "fields/graph/baseline_2d.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <stdexcept>

#include "engine/raster/splat_rasterizer.h"
#include "fields/supervision/supervision_layout.h"

namespace splatrel {

namespace fs = std::filesystem;

PredictedGraph baselineGraph(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                             const std::vector<View>& views, const std::string& dataDir, const RelationshipStore& store,
                             const PredictedGraph& field, TextEncoder& encoder, const Vocabulary& classes,
                             const std::vector<std::string>& predicates, BaselineMode mode) {
  const auto t0 = std::chrono::steady_clock::now();
  if (field.gaussianInstance.size() != model.count) throw std::invalid_argument("baselineGraph: the instances are of another model");
  // Store classes -> the nearest vocabulary class.
  std::vector<int> vocabOf(store.classes(), -1);
  for (uint32_t c = 0; c < store.classes(); ++c) {
    const std::vector<float> e = store.classEmbedding(c);
    float best = -2;
    for (size_t k = 0; k < classes.names.size(); ++k) {
      float d = 0;
      for (size_t j = 0; j < e.size() && j < classes.embeddings[k].size(); ++j) d += e[j] * classes.embeddings[k][j];
      if (d > best) best = d, vocabOf[c] = int(k);
    }
  }
  std::map<std::string, size_t> imageOf;  // frame stem -> store image
  {
    const auto frames = supervisionFrames(dataDir);
    for (size_t i = 0; i < frames.size() && i < store.images(); ++i) imageOf[frames[i].stem] = i;
  }
  const size_t K = field.instances.size();
  std::map<int, size_t> slot;  // instance id -> index
  for (size_t k = 0; k < K; ++k) slot[field.instances[k].id] = k;
  std::vector<std::vector<double>> classVotes(K, std::vector<double>(classes.names.size(), 0.0));
  // Per ordered pair: views seeing both, per predicate the views answering it, the first view's answer.
  struct PairStats {
    int views = 0, emptyViews = 0;  // views seeing both; those among them relating them by nothing
    std::map<std::string, int> answered;
    bool haveFirst = false;
    std::vector<std::string> first;
  };
  std::map<std::pair<size_t, size_t>, PairStats> pairs;
  const auto& mean = model.group(ParamGroup::Means);
  SplatRasterizer raster(ctx, 0);
  GaussianDeviceArrays dev(ctx, "baseline.");
  dev.upload(model);  // the C = 0 rasterizer reads no features
  for (const View& v : views) {
    auto it = imageOf.find(fs::path(v.imagePath).stem().string());
    if (it == imageOf.end()) continue;
    const size_t img = it->second;
    const StoreImage& im = store.image(img);
    const Camera& c = v.camera;
    raster.forward(c, dev, model.count, shDegree, background);
    const std::vector<float> rgbt = raster.readRgbT(), depth = raster.readDepth();
    // Votes (mark, instance) from the visible Gaussians.
    std::map<std::pair<int, size_t>, int> votes;
    for (size_t i = 0; i < model.count; ++i) {
      const int id = field.gaussianInstance[i];
      if (!id) continue;
      const glm::vec4 x = c.viewmat * glm::vec4(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2], 1.0f);
      if (x.z <= 0.05f) continue;
      const float fx = c.fx * x.x / x.z + c.cx, fy = c.fy * x.y / x.z + c.cy;
      if (!(fx >= 0 && fy >= 0 && fx < float(c.width) && fy < float(c.height))) continue;
      const size_t p = size_t(fy) * size_t(c.width) + size_t(fx);
      const float alpha = 1.0f - rgbt[p * 4 + 3];
      if (alpha < 0.5f || std::abs(depth[p] / alpha - x.z) > 0.02f + 0.05f * x.z) continue;
      const int sx = std::min(im.fullWidth - 1, int(fx * float(im.fullWidth) / float(c.width)));
      const int sy = std::min(im.fullHeight - 1, int(fy * float(im.fullHeight) / float(c.height)));
      const int mark = im.markAt(sx, sy);
      if (mark) votes[{mark, slot.at(id)}]++;
    }
    std::map<int, std::pair<size_t, int>> instOf;  // mark -> (instance, votes)
    for (const auto& [key, n] : votes)
      if (n >= 3 && n > instOf[key.first].second) instOf[key.first] = {key.second, n};
    for (const auto& [mark, in] : instOf) {
      const uint32_t cls = store.markClass(img, mark);
      if (cls != RelationshipStore::kUnlabeled && cls < vocabOf.size() && vocabOf[cls] >= 0) classVotes[in.first][size_t(vocabOf[cls])] += 1.0;
    }
    // Pairs of distinct instances seen through marks in this view, with the view's answer for the marks.
    for (const auto& [ms, is] : instOf)
      for (const auto& [mo, io] : instOf) {
        if (ms == mo || is.first == io.first) continue;
        const uint32_t pid = store.pairId(img, ms, mo);
        std::vector<std::string> preds;
        if (pid != RelationshipStore::kNone) preds = phrasePredicates(store.phrase(pid));
        PairStats& st = pairs[{is.first, io.first}];
        st.views++;
        st.emptyViews += preds.empty();
        for (const auto& p : preds) st.answered[p]++;
        if (!st.haveFirst) st.haveFirst = true, st.first = preds;
      }
  }
  PredictedGraph g;
  g.gaussianInstance = field.gaussianInstance;
  g.clusterRadius = field.clusterRadius;
  for (size_t k = 0; k < K; ++k) {
    GraphInstance inst = field.instances[k];
    const double total = std::accumulate(classVotes[k].begin(), classVotes[k].end(), 0.0);
    inst.classProbs.assign(classes.names.size(), 0.0f);
    for (size_t c = 0; c < classes.names.size(); ++c) inst.classProbs[c] = total > 0 ? float(classVotes[k][c] / total) : 0.0f;
    std::vector<size_t> order(classes.names.size());
    for (size_t c = 0; c < order.size(); ++c) order[c] = c;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return inst.classProbs[a] > inst.classProbs[b]; });
    inst.tags.clear();
    for (size_t c = 0; c < order.size() && c < field.instances[k].tags.size(); ++c) inst.tags.push_back({classes.names[order[c]], inst.classProbs[order[c]]});
    g.instances.push_back(std::move(inst));
  }
  for (size_t a = 0; a < K; ++a)
    for (size_t b = 0; b < K; ++b) {
      if (a == b) continue;
      GraphRelation rel;
      rel.subject = g.instances[a].id;
      rel.object = g.instances[b].id;
      auto it = pairs.find({a, b});
      for (const auto& p : predicates) {
        float s = 0.0f;
        if (it != pairs.end()) {
          const PairStats& st = it->second;
          const bool none = p == "none";
          if (mode == BaselineMode::Vote) {
            auto f = st.answered.find(p);
            const int holds = none ? st.emptyViews : f == st.answered.end() ? 0 : f->second;
            s = float(holds) / float(std::max(1, st.views));
          } else {
            s = none ? (st.first.empty() ? 1.0f : 0.0f) : (std::find(st.first.begin(), st.first.end(), p) != st.first.end() ? 1.0f : 0.0f);
          }
        } else if (p == "none") {
          s = 1.0f;  // never seen together: nothing said
        }
        rel.predicates.push_back({p, s});
      }
      std::stable_sort(rel.predicates.begin(), rel.predicates.end(), [](const auto& x, const auto& y) { return x.second > y.second; });
      g.pairs.push_back(std::move(rel));
    }
  g.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return g;
}

}  // namespace splatrel
