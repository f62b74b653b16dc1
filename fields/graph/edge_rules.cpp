#include "fields/graph/edge_rules.h"

#include <algorithm>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <tuple>
#include <unordered_map>

namespace splatrel {

namespace {
const std::set<std::string> kSupport = {"standing on", "lying on", "hanging on", "standing in", "inside", "attached to"};
const std::string kPartOf = "part of", kSameAs = "same as";
// Comparative families: (the predicate saying "s is more", the one saying "s is less").
const std::vector<std::pair<std::string, std::string>> kComparatives = {{"bigger than", "smaller than"}, {"higher than", "lower than"}};

using Key = std::tuple<int, int, std::string>;  // (subject id, object id, predicate)
}  // namespace

PredictedGraph withFusedScores(const PredictedGraph& g, const TeacherEvidence& ev, const std::vector<std::string>& predicates,
                               float fieldViews) {
  if (ev.instanceIds.size() != g.instances.size()) throw std::invalid_argument("withFusedScores: the evidence is of other instances");
  std::unordered_map<int, size_t> row;
  for (size_t k = 0; k < g.instances.size(); ++k) row[g.instances[k].id] = k;
  std::unordered_map<std::string, size_t> predicateIndex;
  for (size_t p = 0; p < predicates.size(); ++p) predicateIndex[predicates[p]] = p;
  PredictedGraph out = g;
  for (auto& r : out.pairs) {
    const PairEvidence* e = ev.find(row.at(r.subject), row.at(r.object));
    if (!e || e->views == 0) continue;
    for (auto& [p, score] : r.predicates) {
      auto pi = predicateIndex.find(p);
      score = fusedScore(e, pi != predicateIndex.end() ? pi->second : size_t(-1), score, fieldViews);
    }
    std::stable_sort(r.predicates.begin(), r.predicates.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  }
  return out;
}

EdgeRuleReport keepEdges(PredictedGraph& g, const TeacherEvidence& ev, const std::vector<std::string>& predicates,
                         const EdgeRuleOptions& o) {
  if (ev.instanceIds.size() != g.instances.size()) throw std::invalid_argument("keepEdges: the evidence is of other instances");
  std::unordered_map<int, size_t> row;
  std::unordered_map<int, const GraphInstance*> inst;
  for (size_t k = 0; k < g.instances.size(); ++k) {
    if (ev.instanceIds[k] != g.instances[k].id) throw std::invalid_argument("keepEdges: the evidence is of other instances");
    row[g.instances[k].id] = k;
    inst[g.instances[k].id] = &g.instances[k];
  }
  std::unordered_map<std::string, size_t> predicateIndex;
  for (size_t p = 0; p < predicates.size(); ++p) predicateIndex[predicates[p]] = p;
  EdgeRuleReport rep;
  std::map<Key, float> kept;
  for (const auto& r : g.pairs) {
    const PairEvidence* e = ev.find(row.at(r.subject), row.at(r.object));
    for (const auto& [p, rho] : r.predicates) {
      if (p == "none") continue;
      if (!e || e->views == 0) {  // never seen together: the field's extrapolation, not kept
        rep.unseenPairs += rho >= o.threshold;
        continue;
      }
      auto pi = predicateIndex.find(p);
      const float fused = fusedScore(e, pi != predicateIndex.end() ? pi->second : size_t(-1), rho, o.fieldViews);
      if (fused >= o.threshold) kept[{r.subject, r.object, p}] = fused;
    }
  }
  rep.fused = int(kept.size());
  auto score = [&](int s, int ob, const std::string& p) {
    auto it = kept.find({s, ob, p});
    return it == kept.end() ? -1.0f : it->second;
  };
  if (o.consistency) {
    // "same as" only within a label.
    for (auto it = kept.begin(); it != kept.end();) {
      const auto& [s, ob, p] = it->first;
      if (p == kSameAs && inst.at(s)->label() != inst.at(ob)->label()) {
        it = kept.erase(it);
        ++rep.sameAsAcrossClasses;
      } else {
        ++it;
      }
    }
    // Comparatives: per unordered pair {a, b} the orientation "a more than b" (a more b, b less a) against "b more
    // than a" (b more a, a less b); the weaker orientation's edges go (ties: the lower id is the larger).
    std::set<std::pair<int, int>> pairsSeen;
    for (const auto& [key, v] : kept) {
      const int a = std::min(std::get<0>(key), std::get<1>(key)), b = std::max(std::get<0>(key), std::get<1>(key));
      pairsSeen.insert({a, b});
    }
    for (const auto& [a, b] : pairsSeen)
      for (const auto& [more, less] : kComparatives) {
        const float ab = std::max(score(a, b, more), score(b, a, less)), ba = std::max(score(b, a, more), score(a, b, less));
        if (ab < 0 || ba < 0) continue;  // one orientation only: consistent
        const bool aWins = ab >= ba;
        const std::vector<Key> losing = aWins ? std::vector<Key>{{b, a, more}, {a, b, less}} : std::vector<Key>{{a, b, more}, {b, a, less}};
        for (const auto& key : losing) rep.comparativeConflicts += int(kept.erase(key));
      }
    // Nothing stands on its own part: s supported by o where "o part of s".
    for (auto it = kept.begin(); it != kept.end();) {
      const auto& [s, ob, p] = it->first;
      if (kSupport.count(p) && score(ob, s, kPartOf) >= 0) {
        it = kept.erase(it);
        ++rep.supportOnOwnPart;
      } else {
        ++it;
      }
    }
    // Support and part-of acyclic: pairs by their strongest such edge, strongest first; a pair that would close a
    // cycle loses its support and part-of edges.
    std::map<std::pair<int, int>, float> strength;
    for (const auto& [key, v] : kept) {
      const auto& [s, ob, p] = key;
      if (!kSupport.count(p) && p != kPartOf) continue;
      float& x = strength[{s, ob}];
      x = std::max(x, v);
    }
    std::vector<std::pair<std::pair<int, int>, float>> order(strength.begin(), strength.end());
    std::stable_sort(order.begin(), order.end(), [](const auto& x, const auto& y) { return x.second > y.second; });
    std::map<int, std::vector<int>> out;  // accepted: subject -> objects
    auto reaches = [&](int from, int to) {
      std::vector<int> stack{from};
      std::set<int> seen{from};
      while (!stack.empty()) {
        const int n = stack.back();
        stack.pop_back();
        if (n == to) return true;
        for (int m : out[n])
          if (seen.insert(m).second) stack.push_back(m);
      }
      return false;
    };
    for (const auto& [pr, v] : order) {
      if (reaches(pr.second, pr.first)) {
        for (auto it = kept.begin(); it != kept.end();) {
          const auto& [s, ob, p] = it->first;
          if (s == pr.first && ob == pr.second && (kSupport.count(p) || p == kPartOf)) {
            it = kept.erase(it);
            ++rep.supportCycles;
          } else {
            ++it;
          }
        }
      } else {
        out[pr.first].push_back(pr.second);
      }
    }
  }
  for (auto& r : g.pairs) {
    r.kept.clear();
    for (const auto& [p, rho] : r.predicates) {
      const float v = score(r.subject, r.object, p);
      if (p != "none" && v >= 0) r.kept.push_back({p, v});
    }
    std::stable_sort(r.kept.begin(), r.kept.end(), [](const auto& x, const auto& y) { return x.second > y.second; });
  }
  rep.kept = int(kept.size());
  return rep;
}

int fuseLabels(PredictedGraph& g, const TeacherEvidence& ev, const std::vector<std::string>& classes, float fieldViews) {
  if (ev.instanceIds.size() != g.instances.size() || ev.classVotes.size() != g.instances.size())
    throw std::invalid_argument("fuseLabels: the evidence is of other instances");
  const float k = std::max(0.0f, fieldViews);
  int changed = 0;
  for (size_t row = 0; row < g.instances.size(); ++row) {
    GraphInstance& inst = g.instances[row];
    if (ev.instanceIds[row] != inst.id) throw std::invalid_argument("fuseLabels: the evidence is of other instances");
    const std::vector<double>& votes = ev.classVotes[row];
    if (votes.size() != classes.size() || inst.classProbs.size() != classes.size())
      throw std::invalid_argument("fuseLabels: vocabularies differ");
    double named = 0;
    for (double v : votes) named += v;
    if (named <= 0) continue;
    std::vector<float> fused(classes.size());
    for (size_t c = 0; c < classes.size(); ++c) fused[c] = float((votes[c] + double(k) * inst.classProbs[c]) / (named + double(k)));
    std::vector<size_t> order(classes.size());
    for (size_t c = 0; c < order.size(); ++c) order[c] = c;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return fused[a] > fused[b]; });
    const std::string before = inst.tags.empty() ? std::string() : inst.label();
    const size_t n = std::max<size_t>(1, inst.tags.size());
    inst.tags.clear();
    for (size_t i = 0; i < order.size() && i < n; ++i) inst.tags.push_back({classes[order[i]], fused[order[i]]});
    inst.classProbs = std::move(fused);
    changed += inst.label() != before;
  }
  return changed;
}

}  // namespace splatrel
