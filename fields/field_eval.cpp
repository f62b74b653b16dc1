#include "fields/field_eval.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <stdexcept>
#include <Eigen/Dense>

#include "engine/io/image_io.h"
#include "fields/scene/scene_truth.h"
#include "fields/supervision/set_of_mark.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
struct Triple {
  int s, o;
  std::string predicate;
};

// stem -> instance map path.
std::map<std::string, std::string> instanceMaps(const std::string& dataDir) {
  std::map<std::string, std::string> out;
  for (const auto& [stem, f] : readSceneMaps(dataDir).frames) out[stem] = f.instance;
  return out;
}
}  // namespace

double adjustedRandIndex(const std::vector<int>& a, const std::vector<int>& b) {
  if (a.size() != b.size() || a.empty()) throw std::invalid_argument("adjustedRandIndex: labelings of different sizes");
  std::map<std::pair<int, int>, double> nij;
  std::map<int, double> ai, bj;
  for (size_t k = 0; k < a.size(); ++k) nij[{a[k], b[k]}]++, ai[a[k]]++, bj[b[k]]++;
  auto c2 = [](double x) { return x * (x - 1) / 2; };
  double sij = 0, sa = 0, sb = 0;
  for (const auto& [k, v] : nij) sij += c2(v);
  for (const auto& [k, v] : ai) sa += c2(v);
  for (const auto& [k, v] : bj) sb += c2(v);
  const double expected = sa * sb / c2(double(a.size())), maxIndex = 0.5 * (sa + sb);
  return maxIndex == expected ? 1.0 : (sij - expected) / (maxIndex - expected);
}

namespace {
// k-means of unit vectors (columns of X), farthest-point initialization from column 0, fixed iteration count.
std::vector<int> kmeans(const Eigen::MatrixXf& X, int k, int iterations) {
  const Eigen::Index n = X.cols();
  std::vector<int> label(size_t(n), 0);
  if (n == 0 || k <= 1) return label;
  Eigen::MatrixXf centers(X.rows(), k);
  centers.col(0) = X.col(0);
  Eigen::VectorXf dmin = (X.colwise() - centers.col(0)).colwise().squaredNorm().transpose();
  for (int c = 1; c < k; ++c) {
    Eigen::Index far;
    dmin.maxCoeff(&far);
    centers.col(c) = X.col(far);
    dmin = dmin.cwiseMin((X.colwise() - centers.col(c)).colwise().squaredNorm().transpose());
  }
  for (int it = 0; it < iterations; ++it) {
    for (Eigen::Index i = 0; i < n; ++i) {
      Eigen::Index best;
      (centers.colwise() - X.col(i)).colwise().squaredNorm().minCoeff(&best);
      label[size_t(i)] = int(best);
    }
    Eigen::MatrixXf sum = Eigen::MatrixXf::Zero(X.rows(), k);
    std::vector<int> count(size_t(k), 0);
    for (Eigen::Index i = 0; i < n; ++i) sum.col(label[size_t(i)]) += X.col(i), count[size_t(label[size_t(i)])]++;
    for (int c = 0; c < k; ++c)
      if (count[size_t(c)]) centers.col(c) = sum.col(c) / float(count[size_t(c)]);
  }
  return label;
}

using Visible = std::function<bool(int)>;  // an instance id seen enough in the view to ask about it

// Instance separation on up to 4096 foreground pixels of visible instances, every n-th in pixel order: the adjusted
// Rand index of k-means on the instance embeddings against the instance map.
void scoreInstances(const FieldDecoders& dec, const FieldView& fv, const std::vector<uint16_t>& inst, const Visible& visible,
                    FieldEvalResult& res) {
  const size_t C = dec.channels, P = inst.size();
  std::vector<size_t> px;
  for (size_t p = 0; p < P; ++p)
    if (inst[p] && visible(inst[p]) && fv.alpha[p] >= 0.5f) px.push_back(p);
  const size_t stride = std::max<size_t>(1, px.size() / 4096);
  std::vector<size_t> pick;
  for (size_t i = 0; i < px.size(); i += stride) pick.push_back(px[i]);
  std::set<int> ids;
  for (size_t p : pick) ids.insert(inst[p]);
  if (ids.size() < 2) return;
  Eigen::MatrixXf X{Eigen::Index(C), Eigen::Index(pick.size())};
  for (size_t k = 0; k < pick.size(); ++k)
    for (size_t c = 0; c < C; ++c) X(Eigen::Index(c), Eigen::Index(k)) = fv.features[pick[k] * C + c];
  Eigen::MatrixXf U = dec.instance.apply(X);
  for (Eigen::Index k = 0; k < U.cols(); ++k) U.col(k) /= std::max(U.col(k).norm(), 1e-8f);
  std::vector<int> truthLabels;
  for (size_t p : pick) truthLabels.push_back(inst[p]);
  res.instanceAri += adjustedRandIndex(kmeans(U, int(ids.size()), 20), truthLabels);
  res.instanceViews++;
}

// Semantic top-1 per visible instance: its pixels' mean semantic direction against the scene's class vocabulary;
// returns how many were right.
int scoreSemantics(const FieldDecoders& dec, const FieldView& fv, const std::vector<uint16_t>& inst, const Visible& visible,
                   const std::map<int, std::string>& classOf, const std::vector<std::string>& vocab,
                   const std::vector<Eigen::VectorXf>& vocabCoords, FieldEvalResult& res) {
  const size_t C = dec.channels, P = inst.size();
  std::map<int, Eigen::VectorXf> meanDir;
  for (size_t a = 0; a < P; a += 16384) {
    const size_t n = std::min<size_t>(16384, P - a);
    Eigen::MatrixXf X{Eigen::Index(C), Eigen::Index(n)};
    for (size_t k = 0; k < n; ++k)
      for (size_t c = 0; c < C; ++c) X(Eigen::Index(c), Eigen::Index(k)) = fv.features[(a + k) * C + c];
    Eigen::MatrixXf Y = dec.semantic.apply(X);
    for (size_t k = 0; k < n; ++k) {
      const int id = inst[a + k];
      if (!id || !visible(id) || fv.alpha[a + k] < 0.5f) continue;
      auto it = meanDir.find(id);
      Eigen::VectorXf y = Y.col(Eigen::Index(k)) / std::max(Y.col(Eigen::Index(k)).norm(), 1e-8f);
      if (it == meanDir.end()) meanDir[id] = y;
      else it->second += y;
    }
  }
  int correct = 0;
  for (const auto& [id, m] : meanDir) {
    if (!classOf.count(id)) continue;
    size_t best = 0;
    float bestCos = -2;
    for (size_t c = 0; c < vocabCoords.size(); ++c) {
      float cs = m.dot(vocabCoords[c]);
      if (cs > bestCos) bestCos = cs, best = c;
    }
    const std::string& cls = classOf.at(id);
    const bool ok = vocab[best] == cls;
    correct += ok;
    res.semanticInstances++;
    res.semanticPerClass[cls].first += ok;
    res.semanticPerClass[cls].second++;
  }
  return correct;
}

// One query's scores from its relevancy map: the top instance (hit@1), chance, and the map's IoU, precision and
// recall against the answers' pixels at the threshold.
void scoreRelevancy(const std::vector<float>& rel, const std::vector<uint16_t>& inst, const std::map<int, size_t>& area,
                    const Visible& visible, const std::set<int>& answers, float threshold, RelationQueryScore& q) {
  const size_t P = inst.size();
  std::map<int, double> sum;
  for (size_t p = 0; p < P; ++p)
    if (inst[p]) sum[inst[p]] += rel[p];
  double best = -1;
  int candidates = 0, answersVisible = 0;
  for (const auto& [id, ar] : area)
    if (id != q.clicked && visible(id)) ++candidates, answersVisible += answers.count(id) ? 1 : 0;
  q.chance = candidates ? double(answersVisible) / candidates : 0.0;
  for (const auto& [id, s] : sum) {
    if (id == q.clicked || !visible(id)) continue;
    double mean = s / double(area.at(id));
    if (mean > best) best = mean, q.top = id;
  }
  q.hit = answers.count(q.top) > 0;
  size_t inter = 0, uni = 0, mapped = 0, truth = 0;
  for (size_t p = 0; p < P; ++p) {
    bool a = rel[p] > threshold, b = inst[p] && answers.count(inst[p]);
    inter += a && b;
    uni += a || b;
    mapped += a;
    truth += b;
  }
  q.iou = uni ? double(inter) / double(uni) : 0.0;
  q.precision = mapped ? double(inter) / double(mapped) : 1.0;
  q.recall = truth ? double(inter) / double(truth) : 0.0;
}

// Per predicate and overall: the queries' means.
void averageScores(FieldEvalResult& res) {
  for (const auto& q : res.queries) {
    for (PredicateScore* s : {&res.perPredicate[q.predicate], &res.overall}) {
      s->queries++;
      s->hitAt1 += q.hit;
      s->iou += q.iou;
      s->chance += q.chance;
      s->precision += q.precision;
      s->recall += q.recall;
    }
  }
  auto mean = [](PredicateScore& s) {
    if (s.queries) s.hitAt1 /= s.queries, s.iou /= s.queries, s.chance /= s.queries, s.precision /= s.queries, s.recall /= s.queries;
  };
  mean(res.overall);
  for (auto& [p, s] : res.perPredicate) mean(s);
}
}  // namespace

bool hasSceneGroundTruth(const std::string& dataDir) {
  if (!hasSceneRelationships(dataDir) || !fs::exists(fs::path(dataDir) / "transforms.json")) return false;
  try {
    return !instanceMaps(dataDir).empty();
  } catch (...) {
    return false;
  }
}

FieldEvalResult evaluateRelationQueries(VulkanContext& ctx, const GaussianModel& model, int shDegree, const FieldDecoders& dec,
                                        TextEncoder& encoder, const std::vector<View>& views, const std::string& dataDir,
                                        const glm::vec3& background, const RelevancyOptions& ro, float minVisible) {
  if (model.featureChannels != dec.channels)
    throw std::runtime_error("the model has " + std::to_string(model.featureChannels) + " feature channels, the field's decoders " +
                             std::to_string(dec.channels));
  auto t0 = std::chrono::steady_clock::now();
  const SceneRelationships truth = readSceneRelationships(dataDir);
  std::vector<Triple> triples;
  for (const auto& t : truth.triples) triples.push_back({t.subject, t.object, t.predicate});
  const auto maps = instanceMaps(dataDir);
  // Embeddings of every predicate and the negatives, once.
  std::set<std::string> predSet;
  for (const auto& t : triples) predSet.insert(t.predicate);
  std::vector<std::string> preds(predSet.begin(), predSet.end());
  auto predVecs = encoder.encode(preds);
  std::map<std::string, std::vector<float>> predVec;
  for (size_t i = 0; i < preds.size(); ++i) predVec[preds[i]] = predVecs[i];
  const auto negatives = encoder.encode(ro.relationNegatives);
  std::map<std::string, RelationTerms> terms;
  for (const auto& p : preds) terms[p] = relationTerms(dec, p, predVec.at(p), negatives, ro.mode);
  // The scene's class vocabulary (objects of relationships.json), in the semantic basis.
  const std::map<int, std::string>& classOf = truth.classOf;
  std::vector<std::string> vocab;
  for (const auto& [id, c] : classOf)
    if (std::find(vocab.begin(), vocab.end(), c) == vocab.end()) vocab.push_back(c);
  std::vector<Eigen::VectorXf> vocabCoords;
  if (dec.hasSemantic() && !vocab.empty())
    for (const auto& e : encoder.encode(vocab)) {
      Eigen::VectorXf t = dec.projectSemantic(e);
      vocabCoords.push_back(t / std::max(t.norm(), 1e-8f));
    }
  int semCorrect = 0;

  SplatRasterizer raster(ctx, model.featureChannels);
  GaussianDeviceArrays dev(ctx, "eval.");
  // The conditioned design renders its head's features per query.
  std::unique_ptr<SplatRasterizer> conditionedRaster;
  std::unique_ptr<GaussianDeviceArrays> conditionedDev;
  if (dec.conditioned()) {
    conditionedRaster = std::make_unique<SplatRasterizer>(ctx, uint32_t(dec.projection.cols()));
    conditionedDev = std::make_unique<GaussianDeviceArrays>(ctx, "eval.conditioned.");
  }
  FieldEvalResult res;
  for (const View& v : views) {
    const std::string stem = fs::path(v.imagePath).stem().string();
    auto mit = maps.find(stem);
    if (mit == maps.end())
      throw std::runtime_error(dataDir + ": view " + stem + " has no instance map (instance_file_path in transforms.json)");
    int w = 0, h = 0, ch = 0;
    std::vector<uint16_t> inst = loadPng16(mit->second, &w, &h, &ch);
    if (ch != 1 || w != v.camera.width || h != v.camera.height)
      throw std::runtime_error(mit->second + ": instance map is " + std::to_string(w) + "x" + std::to_string(h) + "x" + std::to_string(ch) +
                               ", the view is " + std::to_string(v.camera.width) + "x" + std::to_string(v.camera.height) +
                               " (fit without --downscale)");
    const size_t P = inst.size();
    std::map<int, size_t> area;
    for (uint16_t id : inst)
      if (id) area[id]++;
    auto visible = [&](int id) {
      auto it = area.find(id);
      return it != area.end() && double(it->second) >= minVisible * double(P);
    };
    std::map<int, std::pair<int, int>> anchor;
    for (const auto& a : markAnchors(inst, w, h)) anchor[a.mark] = {a.x, a.y};
    // The queries of this view: (clicked, predicate, role) -> answers.
    std::map<std::tuple<int, std::string, int>, std::set<int>> asks;
    for (const auto& t : triples) {
      if (!visible(t.s) || !visible(t.o)) continue;
      asks[{t.s, t.predicate, 0}].insert(t.o);
      asks[{t.o, t.predicate, 1}].insert(t.s);
    }

    FieldView fv = renderFieldView(raster, dev, model, v.camera, shDegree, background);
    scoreInstances(dec, fv, inst, visible, res);
    if (!vocabCoords.empty()) semCorrect += scoreSemantics(dec, fv, inst, visible, classOf, vocab, vocabCoords, res);
    for (const auto& [key, answers] : asks) {
      const auto& [clicked, pred, roleIdx] = key;
      const QueryRole role = roleIdx == 0 ? QueryRole::Subject : QueryRole::Object;
      auto [ax, ay] = anchor.at(clicked);
      RelationQueryScore q;
      q.view = stem;
      q.predicate = pred;
      q.role = role;
      q.clicked = clicked;
      q.answers.assign(answers.begin(), answers.end());
      QueryPoint qp;
      try {
        qp = queryAtPixel(fv, ax, ay);
      } catch (const std::exception&) {
        res.queries.push_back(q);  // the model shows background where the object is: a miss
        continue;
      }
      auto rel = dec.conditioned() ? conditionedRelationRelevancy(*conditionedRaster, *conditionedDev, model, shDegree, background, dec, fv,
                                                                  qp, role, terms.at(pred), ro.temperature)
                                   : relationRelevancy(dec, fv, qp, role, terms.at(pred), ro.temperature);
      scoreRelevancy(rel, inst, area, visible, answers, ro.threshold, q);
      res.queries.push_back(q);
    }
  }
  averageScores(res);
  if (res.instanceViews) res.instanceAri /= res.instanceViews;
  if (!vocabCoords.empty() && res.semanticInstances) {
    res.semanticTop1 = double(semCorrect) / res.semanticInstances;
    res.semanticChance = 1.0 / double(vocab.size());
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace splatrel
