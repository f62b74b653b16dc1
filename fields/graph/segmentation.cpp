#include "fields/graph/segmentation.h"

#include "fields/supervision/class_match.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <unordered_map>

namespace splatrel {

namespace {
std::vector<std::string> words(const std::string& text) {
  std::vector<std::string> out;
  std::string w;
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (std::isalnum(c) || c == '-' || c == '\'') {
      w += char(std::tolower(c));
    } else if (!w.empty()) {
      out.push_back(w);
      w.clear();
    }
  }
  if (!w.empty()) out.push_back(w);
  return out;
}

std::string join(const std::vector<std::string>& w, size_t a, size_t b) {
  std::string s;
  for (size_t i = a; i < b; ++i) s += (s.empty() ? "" : " ") + w[i];
  return s;
}

float cosine(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0, na = 0, nb = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) d += double(a[i]) * b[i], na += double(a[i]) * a[i], nb += double(b[i]) * b[i];
  return na > 0 && nb > 0 ? float(d / std::sqrt(na * nb)) : 0.0f;
}

const std::map<std::string, std::vector<std::string>>& aliases() {
  static const std::map<std::string, std::vector<std::string>> a = {
      {"on", {"standing on", "lying on", "hanging on"}}, {"on top of", {"standing on", "lying on"}},
      {"in", {"inside", "standing in"}},                  {"inside of", {"inside"}},
      {"under", {"lower than"}},                          {"below", {"lower than"}},
      {"beneath", {"lower than"}},                        {"above", {"higher than"}},
      {"over", {"higher than"}},                          {"near", {"close by"}},
      {"next to", {"close by"}},                          {"beside", {"close by"}},
      {"by", {"close by"}}};
  return a;
}

// The nearest vocabulary class when near enough (class_match.h), or an error naming the noun and the classes.
ClassMatch classFor(const std::string& noun, TextEncoder& enc, const Vocabulary& classes) {
  if (auto m = matchClass(classMatchingEncoder(enc), noun, classes.names)) return *m;
  std::string known;
  for (size_t c = 0; c < classes.names.size() && c < 40; ++c) known += (c ? ", " : "") + classes.names[c];
  throw std::runtime_error("no class like '" + noun + "' in the class vocabulary (" + known + (classes.names.size() > 40 ? ", ..." : "") + ")");
}
}  // namespace

RelationQueryText parseRelationQuery(const std::string& text, TextEncoder& enc, const Vocabulary& predicates) {
  RelationQueryText q;
  q.text = text;
  std::vector<std::string> w = words(text);
  if (w.empty()) throw std::runtime_error("the query text is empty");
  static const std::set<std::string> lead = {"the", "a", "an", "all", "every", "which", "what", "that", "is", "are", "find", "show", "me"};
  static const std::set<std::string> open = {"what", "which", "anything", "something", "everything"};
  bool openSubject = false;
  size_t first = 0;
  while (first < w.size() && lead.count(w[first])) openSubject = openSubject || open.count(w[first]), ++first;
  if (first < w.size() && open.count(w[first])) openSubject = true, ++first;
  std::set<std::string> vocab;
  for (const auto& p : predicates.names) vocab.insert(p);
  // Candidate relation spans [i, j) with a non-empty object after them.
  float bestScore = -2;
  size_t bi = 0, bj = 0;
  std::vector<std::string> bestPreds;
  for (size_t i = first; i < w.size(); ++i)
    for (size_t j = i + 1; j < w.size(); ++j) {
      if (!openSubject && i == first) continue;  // a subject needs a word
      if (openSubject && i != first) continue;   // "what <relation> <object>"
      const std::string span = join(w, i, j);
      std::vector<std::string> preds;
      float score = -2;
      auto al = aliases().find(span);
      if (al != aliases().end()) {
        for (const auto& p : al->second)
          if (vocab.count(p)) preds.push_back(p);
        if (!preds.empty()) score = 1.0f;
      }
      if (preds.empty()) {
        const std::vector<float> e = enc.encode({span})[0];
        for (size_t p = 0; p < predicates.names.size(); ++p) {
          if (predicates.names[p] == "none") continue;
          const float v = predicates.names[p] == span ? 1.0f : cosine(e, predicates.embeddings[p]);
          if (v > score) score = v, preds.assign(1, predicates.names[p]);
        }
      }
      // Prefer the better match; on a tie the longer span (it leaves the article-free object).
      if (score > bestScore + 1e-6f || (std::abs(score - bestScore) <= 1e-6f && j - i > bj - bi))
        bestScore = score, bi = i, bj = j, bestPreds = preds;
    }
  if (bestScore < 0.5f) {
    std::string known;
    for (const auto& p : predicates.names)
      if (p != "none") known += (known.empty() ? "" : ", ") + p;
    throw std::runtime_error("cannot find a relation in '" + text + "': expected SUBJECT RELATION OBJECT (\"the picture hanging on the wall\", \"what stands on the table\") with a relation like " + known);
  }
  size_t ob = bj;
  while (ob < w.size() && (w[ob] == "the" || w[ob] == "a" || w[ob] == "an")) ++ob;
  if (ob >= w.size()) throw std::runtime_error("no object after the relation '" + join(w, bi, bj) + "' in '" + text + "'");
  q.subject = openSubject ? "" : join(w, first, bi);
  q.predicateText = join(w, bi, bj);
  q.predicates = bestPreds;
  q.object = join(w, ob, w.size());
  q.predicateScore = bestScore;
  return q;
}

SegmentResult segmentInstances(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model, const std::vector<float>& latents,
                               TextEncoder& enc, const Vocabulary& classes, const Vocabulary& predicates, const std::string& text,
                               const GraphOptions& opt) {
  if (latents.size() != model.count * model.featureChannels) throw std::invalid_argument("segmentInstances: latents of another size than the model's features");
  SegmentResult r;
  r.query = parseRelationQuery(text, enc, predicates);
  const ClassMatch om = classFor(r.query.object, enc, classes);
  r.objectClass = om.name, r.objectMatch = describeMatch(r.query.object, om);
  if (!r.query.subject.empty()) {
    const ClassMatch sm = classFor(r.query.subject, enc, classes);
    r.subjectClass = sm.name, r.subjectMatch = describeMatch(r.query.subject, sm);
  }
  for (const auto& inst : graph.instances)
    if (inst.label() == r.objectClass) r.objectInstances.push_back(inst.id);
  const std::set<int> objects(r.objectInstances.begin(), r.objectInstances.end());
  // Every clustered Gaussian once, instance by instance.
  const size_t C = model.featureChannels;
  const auto& mean = model.group(ParamGroup::Means);
  const auto& logit = model.group(ParamGroup::OpacityLogits);
  std::vector<float> feat, pos, weight;
  std::vector<size_t> start{0};
  for (const auto& inst : graph.instances) {
    for (uint32_t i : inst.gaussians) {
      feat.insert(feat.end(), latents.begin() + long(i * C), latents.begin() + long((i + 1) * C));
      pos.insert(pos.end(), {mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]});
      weight.push_back(sigmoid(logit[i]));
    }
    start.push_back(feat.size() / C);
  }
  const std::vector<std::vector<float>> negatives = enc.encode(opt.relevancy.relationNegatives);
  std::vector<RelationTerms> terms;
  for (const auto& p : r.query.predicates) {
    const size_t k = size_t(std::find(predicates.names.begin(), predicates.names.end(), p) - predicates.names.begin());
    terms.push_back(relationTerms(dec, p, predicates.embeddings.at(k), negatives, opt.relevancy.mode));
  }
  std::vector<float> rho(weight.size());
  // Support and containment need contact: for those predicates an object instance counts only where some Gaussian
  // of it lies within the cluster radius of one of the candidate's (a cup on the shelf board does not stand on the
  // table, whatever the head says; docs/graphs.md measures it).
  static const std::set<std::string> contactPredicates = {"standing on", "lying on", "hanging on", "attached to", "standing in", "inside", "part of"};
  bool needContact = opt.contactForSupport && !r.query.predicates.empty();
  for (const auto& p : r.query.predicates) needContact = needContact && contactPredicates.count(p) > 0;
  const float reach = std::max(graph.clusterRadius, 1e-6f);
  auto boxesMeet = [&](const GraphInstance& a, const GraphInstance& b, float r) {
    for (int d = 0; d < 3; ++d)
      if (a.boxMin[d] - r > b.boxMax[d] || b.boxMin[d] - r > a.boxMax[d]) return false;
    return true;
  };
  std::map<std::pair<int, int>, bool> touched;  // by instance ids, both orders: each pair is tested once
  auto touchingOnce = [&](const GraphInstance& a, const GraphInstance& b) {
    if (!boxesMeet(a, b, reach)) return false;
    std::unordered_map<uint64_t, std::vector<uint32_t>> cells;
    auto key = [&](const glm::ivec3& c) {
      return (uint64_t(uint32_t(c.x) & 0x1FFFFF) << 42) | (uint64_t(uint32_t(c.y) & 0x1FFFFF) << 21) | uint64_t(uint32_t(c.z) & 0x1FFFFF);
    };
    auto at = [&](uint32_t i) { return glm::vec3(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]); };
    for (uint32_t i : b.gaussians) cells[key(glm::ivec3(glm::floor(at(i) / reach)))].push_back(i);
    for (uint32_t i : a.gaussians) {
      const glm::vec3 x = at(i);
      const glm::ivec3 c(glm::floor(x / reach));
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            auto it = cells.find(key(c + glm::ivec3(dx, dy, dz)));
            if (it == cells.end()) continue;
            for (uint32_t j : it->second)
              if (glm::length(at(j) - x) <= reach) return true;
          }
    }
    return false;
  };
  auto touching = [&](const GraphInstance& a, const GraphInstance& b) {
    const std::pair<int, int> key(std::min(a.id, b.id), std::max(a.id, b.id));
    auto it = touched.find(key);
    return it != touched.end() ? it->second : (touched[key] = touchingOnce(a, b));
  };
  // Contact goes through parts: a table whose top does not reach the floor stands on it by its legs. The parts of
  // a candidate are the instances whose mean relevancy for "<instance> part of <candidate>" passes the threshold and
  // whose boxes come within half the candidate's size (at least the radius) of its box: thin legs are mostly faint
  // Gaussians, left out of the clusters, so a leg's instance need not touch the top's. One level.
  const auto partIt = std::find(predicates.names.begin(), predicates.names.end(), std::string("part of"));
  std::optional<RelationTerms> partTerms;
  if (needContact && partIt != predicates.names.end())
    partTerms = relationTerms(dec, "part of", predicates.embeddings[size_t(partIt - predicates.names.begin())], negatives, opt.relevancy.mode);
  auto meanOver = [&](size_t o) {
    double num = 0, den = 0;
    for (size_t j = start[o]; j < start[o + 1]; ++j) num += double(weight[j]) * rho[j], den += weight[j];
    return den > 0 ? float(num / den) : 0.0f;
  };
  for (size_t k = 0; k < graph.instances.size(); ++k) {
    const GraphInstance& s = graph.instances[k];
    if (!(r.subjectClass.empty() ? s.label() != r.objectClass : s.label() == r.subjectClass)) continue;
    SegmentCandidate c{s.id, s.label(), 0.0f, 0, false};
    const QueryPoint q = instanceQuery(s, model, latents);
    std::vector<size_t> parts;
    const glm::vec3 size = s.boxMax - s.boxMin;
    const float partReach = std::max(reach, 0.5f * std::max(size.x, std::max(size.y, size.z)));
    if (partTerms) {
      RelationScorer scorer(dec, q, QueryRole::Object, *partTerms, opt.relevancy.temperature);
      scorer.score(weight.size(), feat.data(), C, pos.data(), nullptr, rho.data());
      for (size_t o = 0; o < graph.instances.size(); ++o)
        if (o != k && !objects.count(graph.instances[o].id) && meanOver(o) > opt.edgeThreshold && boxesMeet(s, graph.instances[o], partReach))
          parts.push_back(o);
    }
    auto contact = [&](size_t o) {
      if (touching(s, graph.instances[o])) return true;
      for (size_t y : parts)
        if (touching(graph.instances[y], graph.instances[o])) return true;
      return false;
    };
    // The candidate's score: the highest mean relevancy (opacity weights) of an object instance, over the query's
    // predicates. (Taking the partner among all instances instead, an answer only where the best partner is an
    // object instance, measured worse: docs/graphs.md.)
    for (const auto& t : terms) {
      RelationScorer scorer(dec, q, QueryRole::Subject, t, opt.relevancy.temperature);
      scorer.score(weight.size(), feat.data(), C, pos.data(), nullptr, rho.data());
      for (size_t o = 0; o < graph.instances.size(); ++o) {
        if (o == k || !objects.count(graph.instances[o].id) || (needContact && !contact(o))) continue;
        const float m = meanOver(o);
        if (m > c.score) c.score = m, c.bestObject = graph.instances[o].id;
      }
    }
    c.kept = c.score > opt.edgeThreshold && objects.count(c.bestObject) > 0;
    r.candidates.push_back(c);
  }
  std::stable_sort(r.candidates.begin(), r.candidates.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  for (const auto& c : r.candidates)
    if (c.kept) r.kept.push_back(c.instance);
  return r;
}

SegmentResult segmentByRelation(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& enc, const Vocabulary& classes,
                                const Vocabulary& predicates, const std::string& text, GraphOptions opt, const std::vector<float>* latents) {
  parseRelationQuery(text, enc, predicates);
  opt.pairFilter = [](const GraphInstance&, const GraphInstance&) { return false; };  // instances only
  PredictedGraph g = buildSceneGraph(dec, model, enc, classes, predicates, opt, latents);
  SegmentResult r = segmentInstances(g, dec, model, latents ? *latents : model.group(ParamGroup::Features), enc, classes, predicates, text, opt);
  r.graph = std::move(g);
  return r;
}

}  // namespace splatrel
