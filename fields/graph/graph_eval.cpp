#include "fields/graph/graph_eval.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <tuple>

#include "engine/io/image_io.h"
#include "engine/io/json_file.h"
#include "fields/scene/scene_truth.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

GroundTruthGraph loadGroundTruthGraph(const std::string& dataDir) {
  const SceneRelationships r = readSceneRelationships(dataDir);
  GroundTruthGraph g;
  g.classOf = r.classOf;
  for (const auto& t : r.triples) g.triples.push_back({t.subject, t.object, t.predicate});
  return g;
}

std::vector<int> gaussianGroundTruth(const GaussianModel& m, const std::vector<View>& views, const std::string& dataDir) {
  const SceneMaps sceneMaps = readSceneMaps(dataDir);
  const double unit = sceneMaps.depthUnit;
  std::map<std::string, std::pair<std::string, std::string>> maps;  // stem -> (instance map, depth map)
  for (const auto& [stem, f] : sceneMaps.frames)
    if (!f.depth.empty()) maps[stem] = {f.instance, f.depth};
  const size_t N = m.count;
  const auto& mean = m.group(ParamGroup::Means);
  std::vector<std::map<int, int>> votes(N);
  size_t used = 0;
  for (const View& v : views) {
    auto it = maps.find(fs::path(v.imagePath).stem().string());
    if (it == maps.end()) continue;
    int w = 0, h = 0, ch = 0, dw = 0, dh = 0, dch = 0;
    const std::vector<uint16_t> inst = loadPng16(it->second.first, &w, &h, &ch);
    const std::vector<uint16_t> depth = loadPng16(it->second.second, &dw, &dh, &dch);
    if (dw != w || dh != h || ch != 1 || dch != 1)
      throw std::runtime_error(it->second.second + ": a depth map of another size than its instance map " + it->second.first);
    ++used;
    const Camera& c = v.camera;
    const float sx = float(w) / float(c.width), sy = float(h) / float(c.height);
    for (size_t i = 0; i < N; ++i) {
      const glm::vec4 x = c.viewmat * glm::vec4(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2], 1.0f);
      if (x.z <= 0.05f) continue;
      const int px = int(std::floor((c.fx * x.x / x.z + c.cx) * sx)), py = int(std::floor((c.fy * x.y / x.z + c.cy) * sy));
      if (px < 0 || py < 0 || px >= w || py >= h) continue;
      const size_t p = size_t(py) * size_t(w) + size_t(px);
      const float z = float(depth[p] * unit);
      if (inst[p] == 0 || z <= 0 || std::abs(x.z - z) > 0.02f + 0.05f * z) continue;
      votes[i][int(inst[p])]++;
    }
  }
  if (!used)
    throw std::runtime_error(dataDir + ": no view has instance and depth maps (instance_file_path, depth_file_path in transforms.json)");
  std::vector<int> out(N, 0);
  for (size_t i = 0; i < N; ++i) {
    int best = 0, bestN = 0, total = 0;
    for (const auto& [id, n] : votes[i]) {
      total += n;
      if (n > bestN) best = id, bestN = n;
    }
    if (total >= 2 && 2 * bestN >= total) out[i] = best;
  }
  return out;
}

namespace {
// A class's index in the vocabulary, classes.size() when it has none.
int classIndex(const std::vector<std::string>& classes, const std::string& c) {
  return int(std::find(classes.begin(), classes.end(), c) - classes.begin());
}

// How the labelled Gaussians fall into objects and instances. Gaussians the ground truth cannot label (truth 0:
// seen on the surface by fewer than two views, or by views that disagree) are void, as unlabelled points are in
// ScanNet's instance benchmark: they count on neither side of an IoU. An interior wall's instance holds its back
// face's Gaussians, which no view sees within the ground truth's 5%; with them in the denominator a wall matched
// nothing however right its labelled Gaussians were.
struct LabelCounts {
  std::map<int, size_t> objectSize;               // per ground-truth object: its labelled Gaussians
  std::map<int, size_t> instanceLabelled;         // per instance: its Gaussians with a label
  std::map<std::pair<int, int>, size_t> overlap;  // (object, instance) -> Gaussians
  // Per instance: the object most of its labelled Gaussians belong to (the smaller id on a tie) and how many.
  std::map<int, std::pair<int, size_t>> majority;
};
LabelCounts labelCounts(const PredictedGraph& g, const std::vector<int>& truth) {
  LabelCounts c;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (truth[i]) c.objectSize[truth[i]]++;
    if (truth[i] && g.gaussianInstance[i]) c.overlap[{truth[i], g.gaussianInstance[i]}]++, c.instanceLabelled[g.gaussianInstance[i]]++;
  }
  for (const auto& [key, n] : c.overlap)
    if (n > c.majority[key.second].second) c.majority[key.second] = {key.first, n};
  return c;
}

// Matches ground-truth objects to instances (the best IoU among the instances whose majority object it is, at
// least minIoU); returns the observable objects, fills r.matchOf and r.unmatched.
std::set<int> matchObjects(const PredictedGraph& g, const GroundTruthGraph& gt, const std::vector<int>& truth, const GraphEvalOptions& o,
                           GraphEvalResult& r) {
  LabelCounts c = labelCounts(g, truth);
  auto& gtSize = c.objectSize;
  auto& labelledOf = c.instanceLabelled;
  auto& overlap = c.overlap;
  auto& majority = c.majority;
  std::set<int> observable;
  for (const auto& [id, cls] : gt.classOf) {
    if (gtSize[id] < size_t(o.minGaussians)) continue;
    observable.insert(id);
    double best = 0;
    int bestInst = 0;
    for (const auto& x : g.instances) {
      auto it = overlap.find({id, x.id});
      if (it == overlap.end() || majority[x.id].first != id) continue;
      const double iou = double(it->second) / double(gtSize[id] + labelledOf[x.id] - it->second);
      if (iou > best) best = iou, bestInst = x.id;
    }
    if (best >= o.minIoU) {
      r.matchOf[id] = bestInst;
      continue;
    }
    GraphEvalResult::Unmatched u;
    u.object = id;
    u.gaussians = gtSize[id];
    size_t most = 0;
    for (const auto& x : g.instances) {
      auto it = overlap.find({id, x.id});
      if (it != overlap.end() && it->second > most)
        most = it->second, u.bestInstance = x.id, u.iou = double(it->second) / double(gtSize[id] + labelledOf[x.id] - it->second);
    }
    if (u.bestInstance) u.instanceMajority = majority[u.bestInstance].first;
    r.unmatched.push_back(u);
  }
  return observable;
}

// Objects: the ground-truth class within the matched instance's top k.
void scoreObjects(const std::set<int>& observable, const std::map<int, const GraphInstance*>& inst, const std::vector<std::string>& classes,
                  const GroundTruthGraph& gt, const GraphEvalOptions& o, std::set<std::string>& missingC, GraphEvalResult& r) {
  for (int id : observable) {
    r.object.total++;
    auto m = r.matchOf.find(id);
    const int c = classIndex(classes, gt.classOf.at(id));
    if (c == int(classes.size())) missingC.insert(gt.classOf.at(id));
    if (m == r.matchOf.end() || c == int(classes.size())) continue;
    // Ties rank pessimistically: a class scoring the same as the true one counts as ahead of it.
    const auto& p = inst.at(m->second)->classProbs;
    int rank = -1;
    for (float v : p) rank += v >= p[size_t(c)];
    for (int k : o.objectK)
      if (rank < k) r.object.hits[k]++;
  }
}

// Predicates and triplets of the ground-truth relationships between matched, observable objects.
void scoreTriples(const PredictedGraph& g, const std::set<int>& observable, const std::map<int, const GraphInstance*>& inst,
                  const std::vector<std::string>& classes, const std::vector<std::string>& predicates, const GroundTruthGraph& gt,
                  const GraphEvalOptions& o, std::set<std::string>& missingP, GraphEvalResult& r) {
  // Pairs by (subject, object) instance.
  std::map<std::pair<int, int>, const GraphRelation*> pairOf;
  for (const auto& rel : g.pairs) pairOf[{rel.subject, rel.object}] = &rel;
  r.triples = int(gt.triples.size());
  for (const auto& tr : gt.triples) {
    if (!observable.count(tr.s) || !observable.count(tr.o)) continue;
    r.triplesObservable++;
    r.predicate.total++, r.triplet.total++;
    r.predicatePer[tr.predicate].total++, r.tripletPer[tr.predicate].total++;
    if (std::find(predicates.begin(), predicates.end(), tr.predicate) == predicates.end()) {
      missingP.insert(tr.predicate);
      continue;
    }
    auto ms = r.matchOf.find(tr.s), mo = r.matchOf.find(tr.o);
    if (ms == r.matchOf.end() || mo == r.matchOf.end() || ms->second == mo->second) continue;
    auto pit = pairOf.find({ms->second, mo->second});
    if (pit == pairOf.end()) continue;
    r.triplesMatched++;
    const auto& preds = pit->second->predicates;  // best first
    float score = 0;
    for (const auto& [name, v] : preds)
      if (name == tr.predicate) score = v;
    int rank = -1;  // ties pessimistic, as for the classes
    for (const auto& [name, v] : preds) rank += v >= score;
    for (int k : o.predicateK)
      if (rank < k) r.predicate.hits[k]++, r.predicatePer[tr.predicate].hits[k]++;
    // Triplet: the rank of (class s, class o, predicate) among every class x class x predicate combination of the
    // pair, scored p_s(a) p_o(b) p(predicate).
    const int cs = classIndex(classes, gt.classOf.at(tr.s)), co = classIndex(classes, gt.classOf.at(tr.o));
    if (cs == int(classes.size()) || co == int(classes.size())) continue;
    const auto& ps = inst.at(ms->second)->classProbs;
    const auto& po = inst.at(mo->second)->classProbs;
    const double target = double(ps[size_t(cs)]) * double(po[size_t(co)]) * double(score);
    std::vector<float> sortedPo(po.begin(), po.end());
    std::sort(sortedPo.begin(), sortedPo.end());
    // Combinations scoring at least the ground truth's, itself excluded (ties pessimistic: a ground truth scoring 0
    // is behind every combination).
    size_t above = 0;
    for (const auto& [name, pv] : preds)
      for (float a : ps) {
        const double f = double(a) * double(pv);
        if (target <= 0) {
          above += sortedPo.size();
          continue;
        }
        if (f <= 0) continue;
        const float need = float(target / f);  // po[b] >= need
        above += size_t(sortedPo.end() - std::lower_bound(sortedPo.begin(), sortedPo.end(), need));
      }
    above = above > 0 ? above - 1 : 0;
    for (int k : o.tripletK)
      if (above < size_t(k)) r.triplet.hits[k]++, r.tripletPer[tr.predicate].hits[k]++;
  }
}

// Edges: the kept ones of every pair, judged by the objects their instances are matched to.
void scoreEdges(const PredictedGraph& g, const std::set<int>& observable, const GroundTruthGraph& gt, GraphEvalResult& r) {
  r.instances = int(g.instances.size());
  r.instanceRatio = r.observable ? double(r.instances) / double(r.observable) : 0.0;
  std::map<int, int> objectOfInstance;
  for (const auto& [obj, i] : r.matchOf) objectOfInstance[i] = obj;
  std::set<std::tuple<int, int, std::string>> truthSet;
  for (const auto& tr : gt.triples)
    if (observable.count(tr.s) && observable.count(tr.o) && truthSet.insert({tr.s, tr.o, tr.predicate}).second)
      r.edges.truth++, r.edgesPer[tr.predicate].truth++;
  for (const auto& rel : g.pairs) {
    auto s = objectOfInstance.find(rel.subject), ob = objectOfInstance.find(rel.object);
    for (const auto& [name, v] : g.edgesOf(rel)) {
      const bool ok = s != objectOfInstance.end() && ob != objectOfInstance.end() && truthSet.count({s->second, ob->second, name});
      r.edges.kept++, r.edgesPer[name].kept++;
      r.edges.correct += ok, r.edgesPer[name].correct += ok;
    }
  }
}
}  // namespace

GraphEvalResult evaluateGraph(const PredictedGraph& g, const std::vector<std::string>& classes, const std::vector<std::string>& predicates,
                              const GroundTruthGraph& gt, const std::vector<int>& truth, const GraphEvalOptions& o) {
  if (truth.size() != g.gaussianInstance.size()) throw std::invalid_argument("evaluateGraph: the ground truth is for another model");
  GraphEvalResult r;
  r.objects = int(gt.classOf.size());
  const std::set<int> observable = matchObjects(g, gt, truth, o, r);
  r.observable = int(observable.size());
  r.matched = int(r.matchOf.size());
  std::map<int, const GraphInstance*> inst;
  for (const auto& x : g.instances) inst[x.id] = &x;
  std::set<std::string> missingC, missingP;
  scoreObjects(observable, inst, classes, gt, o, missingC, r);
  scoreTriples(g, observable, inst, classes, predicates, gt, o, missingP, r);
  scoreEdges(g, observable, gt, r);
  r.missingClasses.assign(missingC.begin(), missingC.end());
  r.missingPredicates.assign(missingP.begin(), missingP.end());
  return r;
}

std::vector<SegmentationQuery> loadSegmentationQueries(const std::string& path) {
  json j = readJsonFile(path);
  std::vector<SegmentationQuery> out;
  try {
    for (const auto& q : j.at("queries")) {
      SegmentationQuery s;
      s.text = q.at("text").get<std::string>();
      s.answers = q.at("answers").get<std::vector<int>>();
      if (s.text.empty() || s.answers.empty())
        throw std::runtime_error("query " + std::to_string(out.size()) + ": empty text or no answers");
      out.push_back(s);
    }
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": queries[" + std::to_string(out.size()) + "]: " + e.what());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  if (out.empty()) throw std::runtime_error(path + ": no queries");
  return out;
}

std::vector<std::string> loadNegativeQueries(const std::string& path) {
  json j = readJsonFile(path);
  std::vector<std::string> out;
  if (!j.contains("negatives")) return out;
  try {
    for (const auto& q : j.at("negatives")) {
      out.push_back(q.get<std::string>());
      if (out.back().empty()) throw std::runtime_error("an empty text");
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": negatives[" + std::to_string(out.size()) + "]: " + e.what());
  }
  return out;
}

SegmentationEval evaluateSegmentation(const PredictedGraph& g, const std::vector<int>& truth, const std::vector<SegmentationQuery>& queries,
                                      const std::vector<std::vector<int>>& answered, const std::vector<std::string>& errors,
                                      const GraphEvalOptions& options) {
  if (answered.size() != queries.size() || errors.size() != queries.size())
    throw std::invalid_argument("evaluateSegmentation: one answer per query");
  LabelCounts c = labelCounts(g, truth);
  // Each instance's majority object over its labelled Gaussians (at least half of them), else 0.
  std::map<int, int> objectOf;
  for (const auto& [inst, m] : c.majority) objectOf[inst] = 2 * m.second >= c.instanceLabelled[inst] ? m.first : 0;
  std::map<int, size_t>& labelledOf = c.objectSize;
  std::set<int> held;  // objects some instance is at least half
  for (const auto& [inst, o] : objectOf)
    if (o) held.insert(o);
  SegmentationEval e;
  for (size_t k = 0; k < queries.size(); ++k) {
    SegmentationScore s;
    s.text = queries[k].text;
    s.error = errors[k];
    s.answers = queries[k].answers;
    s.instances = answered[k];
    std::set<int> objs, want(s.answers.begin(), s.answers.end()), inst(s.instances.begin(), s.instances.end());
    for (int i : s.instances) {
      const int o = objectOf.count(i) ? objectOf[i] : 0;
      s.objects.push_back(o);
      objs.insert(o);
    }
    s.correct = s.error.empty() && objs == want;
    size_t inter = 0, uni = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      if (!truth[i]) continue;  // void: see evaluateGraph
      const bool p = inst.count(g.gaussianInstance[i]) > 0, t = want.count(truth[i]) > 0;
      inter += p && t;
      uni += p || t;
    }
    s.iou = uni ? double(inter) / double(uni) : 0.0;
    for (int a : s.answers) {
      const size_t n = labelledOf.count(a) ? labelledOf[a] : 0;
      if (n < size_t(options.minGaussians))
        s.unreachable.push_back(std::to_string(a) + " unobservable (" + std::to_string(n) + " labelled Gaussians)");
      else if (!held.count(a)) s.unreachable.push_back(std::to_string(a) + " in no instance of its own");
    }
    e.accuracy += s.correct;
    e.meanIoU += s.iou;
    if (s.unreachable.empty()) e.reachable++, e.reachableAccuracy += s.correct;
    e.queries.push_back(s);
  }
  if (!queries.empty()) e.accuracy /= double(queries.size()), e.meanIoU /= double(queries.size());
  if (e.reachable) e.reachableAccuracy /= double(e.reachable);
  return e;
}

}  // namespace splatrel
