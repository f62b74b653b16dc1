#include "fields/graph/baseline_2d.h"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <stdexcept>

namespace splatrel {

PredictedGraph baselineGraph(const TeacherEvidence& ev, const PredictedGraph& field, const Vocabulary& classes,
                             const std::vector<std::string>& predicates, BaselineMode mode, float threshold) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t K = field.instances.size();
  if (ev.instanceIds.size() != K) throw std::invalid_argument("baselineGraph: the evidence is of other instances");
  for (size_t k = 0; k < K; ++k)
    if (ev.instanceIds[k] != field.instances[k].id) throw std::invalid_argument("baselineGraph: the evidence is of other instances");
  PredictedGraph g;
  g.gaussianInstance = field.gaussianInstance;
  g.clusterRadius = field.clusterRadius;
  for (size_t k = 0; k < K; ++k) {
    GraphInstance inst = field.instances[k];
    const auto& votes = ev.classVotes[k];
    const double total = std::accumulate(votes.begin(), votes.end(), 0.0);
    inst.classProbs.assign(classes.names.size(), 0.0f);
    for (size_t c = 0; c < classes.names.size(); ++c) inst.classProbs[c] = total > 0 ? float(votes[c] / total) : 0.0f;
    std::vector<size_t> order(classes.names.size());
    std::iota(order.begin(), order.end(), size_t(0));
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return inst.classProbs[a] > inst.classProbs[b]; });
    inst.tags.clear();
    for (size_t c = 0; c < order.size() && c < field.instances[k].tags.size(); ++c)
      inst.tags.push_back({classes.names[order[c]], inst.classProbs[order[c]]});
    g.instances.push_back(std::move(inst));
  }
  for (size_t a = 0; a < K; ++a)
    for (size_t b = 0; b < K; ++b) {
      if (a == b) continue;
      GraphRelation rel;
      rel.subject = g.instances[a].id;
      rel.object = g.instances[b].id;
      const PairEvidence* st = ev.find(a, b);
      for (size_t p = 0; p < predicates.size(); ++p) {
        const bool none = predicates[p] == "none";
        float s = 0.0f;
        if (st) {
          if (mode == BaselineMode::Vote) {
            const int holds = none ? st->emptyViews : st->answered[p];
            s = float(holds) / float(std::max(1, st->views));
          } else {
            s = none ? (st->first.empty() ? 1.0f : 0.0f)
                     : (std::find(st->first.begin(), st->first.end(), int(p)) != st->first.end() ? 1.0f : 0.0f);
          }
        } else if (none) {
          s = 1.0f;  // never seen together: nothing said
        }
        rel.predicates.push_back({predicates[p], s});
      }
      std::stable_sort(rel.predicates.begin(), rel.predicates.end(), [](const auto& x, const auto& y) { return x.second > y.second; });
      g.pairs.push_back(std::move(rel));
    }
  keepEdgesAbove(g, threshold);
  g.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return g;
}

}  // namespace splatrel
