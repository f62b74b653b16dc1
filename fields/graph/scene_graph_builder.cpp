#include "fields/graph/scene_graph_builder.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <stdexcept>

#include "fields/scene/scene_truth.h"

namespace splatrel {

using nlohmann::json;

Vocabulary embedVocabulary(TextEncoder& encoder, const std::vector<std::string>& names) {
  Vocabulary v;
  v.names = names;
  v.embeddings = encoder.encode(names);
  if (v.embeddings.size() != names.size())
    throw std::runtime_error("text encoder " + encoder.id() + " returned the wrong number of embeddings");
  return v;
}

std::vector<int> instanceIdsOf(const PredictedGraph& g) {
  std::vector<int> ids;
  for (const auto& inst : g.instances) ids.push_back(inst.id);
  return ids;
}

std::vector<std::string> readVocabularyFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the vocabulary file");
  std::vector<std::string> out;
  std::set<std::string> seen;
  std::string line;
  for (int no = 1; std::getline(in, line); ++no) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t b = line.find_first_not_of(" \t"), e = line.find_last_not_of(" \t");
    if (b == std::string::npos || line[b] == '#') continue;
    std::string t = line.substr(b, e - b + 1);
    if (t.size() > 200) throw std::runtime_error(path + ":" + std::to_string(no) + ": a phrase of more than 200 characters");
    if (!seen.insert(t).second) throw std::runtime_error(path + ":" + std::to_string(no) + ": '" + t + "' repeats an earlier line");
    out.push_back(t);
  }
  if (out.empty()) throw std::runtime_error(path + ": the vocabulary file has no phrase");
  return out;
}

std::vector<std::string> sceneClassVocabulary(const std::string& dataDir) {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const auto& o : readSceneObjects(dataDir))
    if (seen.insert(o.className).second) out.push_back(o.className);
  return out;
}

std::vector<std::string> scenePredicateVocabulary(const std::string& dataDir) {
  if (!hasSceneRelationships(dataDir)) return {};
  std::vector<std::string> out{"none"};
  std::set<std::string> seen{"none"};
  for (const auto& p : readSceneRelationships(dataDir).predicates)
    if (seen.insert(p).second) out.push_back(p);
  return out.size() > 1 ? out : std::vector<std::string>{};
}

std::vector<std::string> trainedPredicateVocabulary(const FieldDecoders& dec) {
  std::vector<std::string> out{"none"};
  std::set<std::string> seen{"none"};
  for (const auto& set : dec.vocabulary)
    for (const auto& p : phrasePredicates(set))
      if (seen.insert(p).second) out.push_back(p);
  return out;
}

void keepEdgesAbove(PredictedGraph& g, float threshold) {
  for (auto& r : g.pairs) {
    r.kept.clear();
    for (const auto& p : r.predicates)
      if (p.first != "none" && p.second > threshold) r.kept.push_back(p);
  }
}

namespace {

// rho of one relation feature r (basis coordinates) for a predicate's terms (docs/fields.md).
float relevancyOf(const Eigen::VectorXf& r, const RelationTerms& t, float temperature) {
  const float n = std::max(r.norm(), 1e-8f);
  const float pos = (t.positives.transpose() * r).maxCoeff() / n;
  const float neg = t.negatives.cols() ? (t.negatives.transpose() * r).maxCoeff() / n : -1.0f;
  return sigmoid(temperature * (pos - neg));
}
}  // namespace

QueryPoint instanceQuery(const GraphInstance& inst, const GaussianModel& model, const std::vector<float>& feat) {
  const size_t C = model.featureChannels;
  const auto& mean = model.group(ParamGroup::Means);
  const auto& logit = model.group(ParamGroup::OpacityLogits);
  QueryPoint q;
  q.feature.assign(C, 0.0f);
  double w = 0;
  std::vector<double> acc(C, 0.0);
  float best = 1e30f;
  for (uint32_t i : inst.gaussians) {
    const float op = sigmoid(logit[i]);
    for (size_t c = 0; c < C; ++c) acc[c] += double(op) * feat[i * C + c];
    w += op;
    const glm::vec3 x(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]);
    const float d = glm::length(x - inst.centroid);
    if (d < best) best = d, q.position = x;
  }
  for (size_t c = 0; c < C; ++c) q.feature[c] = float(acc[c] / std::max(w, 1e-12));
  return q;
}

std::vector<View> liftingViews(const std::vector<View>& views, size_t max) {
  if (views.size() <= max || max == 0) return views;
  std::vector<View> out;
  for (size_t k = 0; k < max; ++k) out.push_back(views[k * views.size() / max]);
  return out;
}

std::vector<float> liftedLatents(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                                 const std::vector<View>& views, std::vector<uint16_t>* seenOut) {
  const size_t N = model.count, C = model.featureChannels;
  if (C == 0) throw std::runtime_error("liftedLatents: the model has no feature channels");
  SplatRasterizer raster(ctx, uint32_t(C));
  GaussianDeviceArrays dev(ctx, "lift.");
  std::vector<double> acc(N * C, 0.0);
  std::vector<uint16_t> seen(N, 0);
  const auto& mean = model.group(ParamGroup::Means);
  for (const View& v : views) {
    const FieldView fv = renderFieldView(raster, dev, model, v.camera, shDegree, background);
    const Camera& c = v.camera;
    for (size_t i = 0; i < N; ++i) {
      const glm::vec4 x = c.viewmat * glm::vec4(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2], 1.0f);
      if (x.z <= 0.05f) continue;
      const float fx = c.fx * x.x / x.z + c.cx, fy = c.fy * x.y / x.z + c.cy;
      if (!(fx >= 0 && fy >= 0 && fx < float(c.width) && fy < float(c.height))) continue;
      const size_t p = size_t(fy) * size_t(c.width) + size_t(fx);
      if (fv.alpha[p] < 0.5f || std::abs(fv.depth[p] - x.z) > 0.02f + 0.05f * x.z) continue;
      for (size_t k = 0; k < C; ++k) acc[i * C + k] += fv.features[p * C + k];
      if (seen[i] < 65535) seen[i]++;
    }
  }
  std::vector<float> out(model.group(ParamGroup::Features));
  for (size_t i = 0; i < N; ++i)
    if (seen[i])
      for (size_t k = 0; k < C; ++k) out[i * C + k] = float(acc[i * C + k] / double(seen[i]));
  if (seenOut) *seenOut = std::move(seen);
  return out;
}

namespace {
// The instances: the training views' masks associated across views (opt.masks) or the instance embedding's modes,
// then refined by each Gaussian's nearest class (opt.refineByClass).
InstanceClusters findInstances(const GraphOptions& opt, const std::vector<glm::vec3>& pos, const std::vector<float>& opacity,
                               const Eigen::MatrixXf& E, const Eigen::MatrixXf& S, const Eigen::MatrixXf& classCoords) {
  const size_t N = pos.size();
  std::vector<int> nearestClass(N, 0);
  Eigen::MatrixXf classCos;  // classes x N: cosines of each Gaussian's semantic feature to the classes
  if (opt.splitByClass || opt.refineByClass) {
    classCos = classCoords.transpose() * S;
    for (Eigen::Index i = 0; i < classCos.cols(); ++i) {
      classCos.col(i) /= std::max(S.col(i).norm(), 1e-8f);
      Eigen::Index best;
      classCos.col(i).maxCoeff(&best);
      nearestClass[size_t(i)] = int(best);
    }
  }
  InstanceClusters cl;
  if (opt.masks) {
    cl = associateMasks(*opt.masks, opacity, opt.maskAssociation);
    cl.radius = clusterRadius(pos, opacity, opt.cluster);
    if (opt.maskAssociation.fragmentGap >= 0) {
      if (classCos.size() == 0) {  // the class of every Gaussian, for the fragments' labels
        classCos = classCoords.transpose() * S;
        for (Eigen::Index i = 0; i < classCos.cols(); ++i) {
          Eigen::Index best;
          classCos.col(i).maxCoeff(&best);
          nearestClass[size_t(i)] = int(best);
        }
      }
      joinFragments(*opt.masks, pos, nearestClass, cl, opt.maskAssociation);
    }
  } else {
    cl = clusterInstances(pos, E, opacity, opt.cluster, opt.splitByClass ? &nearestClass : nullptr);
  }
  if (opt.refineByClass) refineByClass(pos, nearestClass, cl, &classCos, opt.classRefineGap);
  return cl;
}

// One instance per cluster: its Gaussians, box, opacity-weighted centroid and softmax over the classes of the
// opacity-weighted mean semantic feature, with its top tags.
void labelInstances(const InstanceClusters& cl, const std::vector<glm::vec3>& pos, const std::vector<float>& opacity,
                    const Eigen::MatrixXf& S, const Eigen::MatrixXf& classCoords, const Vocabulary& classes, const GraphOptions& opt,
                    PredictedGraph& g) {
  for (size_t k = 0; k < cl.members.size(); ++k) {
    GraphInstance inst;
    inst.id = int(k) + 1;
    inst.gaussians = cl.members[k];
    Eigen::VectorXf s = Eigen::VectorXf::Zero(S.rows());
    double w = 0;
    glm::dvec3 c(0.0);
    inst.boxMin = glm::vec3(1e30f), inst.boxMax = glm::vec3(-1e30f);
    for (uint32_t i : inst.gaussians) {
      s += opacity[i] * S.col(Eigen::Index(i));
      c += double(opacity[i]) * glm::dvec3(pos[i]);
      w += opacity[i];
      inst.boxMin = glm::min(inst.boxMin, pos[i]);
      inst.boxMax = glm::max(inst.boxMax, pos[i]);
      g.gaussianInstance[i] = inst.id;
    }
    inst.centroid = glm::vec3(c / std::max(w, 1e-12));
    const Eigen::VectorXf cosv = classCoords.transpose() * (s / std::max(s.norm(), 1e-8f));
    Eigen::VectorXf p = (opt.classTemperature * (cosv.array() - cosv.maxCoeff())).exp();
    p /= p.sum();
    inst.classProbs.assign(p.data(), p.data() + p.size());
    std::vector<size_t> order(classes.names.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p(Eigen::Index(a)) > p(Eigen::Index(b)); });
    for (size_t i = 0; i < order.size() && int(i) < std::max(1, opt.topTags); ++i)
      inst.tags.push_back({classes.names[order[i]], p(Eigen::Index(order[i]))});
    g.instances.push_back(std::move(inst));
  }
}

// Relations: each instance in turn is the query (its opacity-weighted mean latent at its member nearest to the
// centroid); the relation head on every clustered Gaussian, unit outputs averaged per other instance (opacity
// weights), each predicate scored on the mean.
void scorePairs(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& encoder, const Vocabulary& predicates,
                const GraphOptions& opt, const std::vector<float>& feat, const std::vector<glm::vec3>& pos,
                const std::vector<float>& opacity, PredictedGraph& g) {
  const size_t C = dec.channels;
  std::vector<std::vector<float>> negatives = encoder.encode(opt.relevancy.relationNegatives);
  std::vector<RelationTerms> terms;
  for (size_t p = 0; p < predicates.names.size(); ++p)
    terms.push_back(relationTerms(dec, predicates.names[p], predicates.embeddings[p], negatives, opt.relevancy.mode));
  std::vector<uint32_t> all;
  for (const auto& inst : g.instances) all.insert(all.end(), inst.gaussians.begin(), inst.gaussians.end());
  std::vector<float> allFeat(all.size() * C), allPos(all.size() * 3);
  for (size_t k = 0; k < all.size(); ++k) {
    std::copy(&feat[all[k] * C], &feat[all[k] * C] + C, &allFeat[k * C]);
    for (int d = 0; d < 3; ++d) allPos[k * 3 + size_t(d)] = pos[all[k]][d];
  }
  const Eigen::Index K = dec.relationBasis.rows();
  const Eigen::Index outDim = dec.conditioned() ? dec.projection.cols() : K;
  std::vector<float> Y;
  std::vector<size_t> start(g.instances.size() + 1, 0);  // each instance's first row in `all`
  for (size_t k = 0; k < g.instances.size(); ++k) start[k + 1] = start[k] + g.instances[k].gaussians.size();
  for (const auto& qi : g.instances) {
    // The other instances this query is scored against (opt.pairFilter), as runs of rows of `all`.
    std::vector<size_t> objects;
    for (size_t k = 0; k < g.instances.size(); ++k)
      if (g.instances[k].id != qi.id && (!opt.pairFilter || opt.pairFilter(qi, g.instances[k]))) objects.push_back(k);
    if (objects.empty()) continue;
    const QueryPoint q = instanceQuery(qi, model, feat);
    RelationScorer scorer(dec, q, QueryRole::Subject, terms[0], opt.relevancy.temperature);
    const bool every = objects.size() + 1 == g.instances.size();
    if (every) {
      Y.resize(all.size() * size_t(outDim));
      scorer.headOutputs(all.size(), allFeat.data(), C, allPos.data(), Y.data());
    }
    for (size_t k : objects) {
      const GraphInstance& oi = g.instances[k];
      const size_t count = oi.gaussians.size();
      const float* rows = nullptr;
      if (every) {
        rows = &Y[start[k] * size_t(outDim)];
      } else {
        Y.resize(count * size_t(outDim));
        scorer.headOutputs(count, &allFeat[start[k] * C], C, &allPos[start[k] * 3], Y.data());
        rows = Y.data();
      }
      Eigen::VectorXf r = Eigen::VectorXf::Zero(K);
      for (size_t j = 0; j < count; ++j) {
        const Eigen::Map<const Eigen::VectorXf> y(rows + j * size_t(outDim), outDim);
        Eigen::VectorXf z = dec.conditioned() ? Eigen::VectorXf(dec.projection * y) : Eigen::VectorXf(y);
        r += opacity[oi.gaussians[j]] * z / std::max(z.norm(), 1e-8f);
      }
      GraphRelation rel;
      rel.subject = qi.id;
      rel.object = oi.id;
      for (size_t p = 0; p < predicates.names.size(); ++p)
        rel.predicates.push_back({predicates.names[p], relevancyOf(r, terms[p], opt.relevancy.temperature)});
      std::stable_sort(rel.predicates.begin(), rel.predicates.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
      g.pairs.push_back(std::move(rel));
    }
  }
}
}  // namespace

PredictedGraph buildSceneGraph(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& encoder, const Vocabulary& classes,
                               const Vocabulary& predicates, const GraphOptions& opt, const std::vector<float>* latents) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t N = model.count, C = dec.channels;
  if (model.featureChannels != C)
    throw std::runtime_error("the model has " + std::to_string(model.featureChannels) + " feature channels, the field " +
                             std::to_string(C));
  if (!dec.hasSemantic())
    throw std::runtime_error("the field has no semantic head (its store held no class names): instances cannot be labelled");
  if (classes.names.empty()) throw std::runtime_error("the class vocabulary is empty");
  if (predicates.names.empty()) throw std::runtime_error("the predicate vocabulary is empty");
  const auto& mean = model.group(ParamGroup::Means);
  const auto& logit = model.group(ParamGroup::OpacityLogits);
  if (latents && latents->size() != N * C)
    throw std::invalid_argument("buildSceneGraph: latents of another size than the model's features");
  const auto& feat = latents ? *latents : model.group(ParamGroup::Features);
  std::vector<glm::vec3> pos(N);
  std::vector<float> opacity(N);
  for (size_t i = 0; i < N; ++i) {
    pos[i] = glm::vec3(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]);
    opacity[i] = sigmoid(logit[i]);
  }
  const Eigen::Map<const Eigen::MatrixXf> F(feat.data(), Eigen::Index(C), Eigen::Index(N));
  Eigen::MatrixXf E = dec.instance.apply(F);
  for (Eigen::Index i = 0; i < E.cols(); ++i) E.col(i) /= std::max(E.col(i).norm(), 1e-8f);
  // The semantic head on each Gaussian's latent: its nearest class splits the clusters (opt.splitByClass) or moves
  // it to a touching instance of that class (opt.refineByClass), and the opacity-weighted mean per instance gives
  // the instance's softmax over the classes.
  const Eigen::MatrixXf S = dec.semantic.apply(F);
  Eigen::MatrixXf classCoords(S.rows(), Eigen::Index(classes.names.size()));
  for (size_t c = 0; c < classes.names.size(); ++c) {
    Eigen::VectorXf t = dec.projectSemantic(classes.embeddings[c]);
    classCoords.col(Eigen::Index(c)) = t / std::max(t.norm(), 1e-8f);
  }
  InstanceClusters cl = findInstances(opt, pos, opacity, E, S, classCoords);

  PredictedGraph g;
  g.clusterRadius = cl.radius;
  g.gaussianInstance.assign(N, 0);
  labelInstances(cl, pos, opacity, S, classCoords, classes, opt, g);

  scorePairs(dec, model, encoder, predicates, opt, feat, pos, opacity, g);
  keepEdgesAbove(g, opt.edgeThreshold);
  g.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return g;
}

GraphExport graphExport(const PredictedGraph& g, const std::vector<std::string>& predicates, const std::string& scan, float threshold,
                        const std::string& rule) {
  GraphExport e;
  e.scan = scan;
  e.predicates = predicates;
  e.edgeThreshold = threshold;
  for (const auto& inst : g.instances)
    e.objects.push_back(
        {inst.id, inst.label(), inst.tags, inst.labelScore(), inst.boxMin, inst.boxMax, inst.centroid, inst.gaussians.size()});
  for (const auto& r : g.pairs)
    for (const auto& [p, s] : g.edgesOf(r)) {
      char why[96];
      std::snprintf(why, sizeof why, "kept by the %s rule, score %.3f", rule.c_str(), s);
      e.relations.push_back({r.subject, r.object, p, s, why});
    }
  return e;
}

}  // namespace splatrel
