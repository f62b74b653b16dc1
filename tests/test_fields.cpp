// The relationship field: decoder and loss gradients against finite differences, and fits on the project's
// scene scored by the relation-query protocol.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "engine/io/dataset.h"
#include "engine/train/evaluate.h"
#include "engine/train/trainer.h"
#include "fields/field_eval.h"
#include "fields/field_query.h"
#include "fields/graph/baseline_2d.h"
#include "fields/graph/edge_rules.h"
#include "fields/graph/graph_eval.h"
#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/segmentation.h"
#include "fields/heads/mlp.h"
#include "fields/relation_field.h"
#include "fields/scene/scene_dataset.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tests/gpu_fixture.h"
#include "tests/temp_dir.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
// A scene dataset of the default scene with the simulated teacher and its relationship store.
fs::path supervisedScene(const std::string& name, int views, int size, bool noisy, const std::string& scene = "living_room") {
  fs::path dir = test::freshTempDir(name);
  SceneDatasetOptions so;
  so.views = views;
  so.width = so.height = size;
  if (!noisy) so.noise = TeacherNoise::none();
  writeSceneDataset(test::gpu(), loadGltfScene(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/" + scene + ".gltf"), so, dir.string());
  HashTextEncoder enc;
  RelationshipStore st = buildSupervisionStore(dir.string(), enc, "", 4, 40, nullptr);
  fs::create_directories(dir / "relations");
  st.save((dir / "relations" / "store.bin").string());
  return dir;
}

struct ErrStats {
  double median = 0, within = 0;
};
ErrStats relErrors(const std::vector<std::pair<double, double>>& pairs, double tol) {
  double maxAbs = 0;
  for (auto [a, f] : pairs) maxAbs = std::max(maxAbs, std::abs(f));
  std::vector<double> rel;
  for (auto [a, f] : pairs) rel.push_back(std::abs(a - f) / std::max({std::abs(a), std::abs(f), 1e-3 * maxAbs + 1e-12}));
  std::sort(rel.begin(), rel.end());
  ErrStats s;
  s.median = rel[rel.size() / 2];
  s.within = double(std::count_if(rel.begin(), rel.end(), [&](double e) { return e <= tol; })) / double(rel.size());
  return s;
}
}  // namespace

TEST_CASE("Mlp backward matches finite differences (parameters and inputs)", "[fields][gradients]") {
  Mlp net({7, 9, 6, 4}, 3);
  std::mt19937 rng(1);
  std::normal_distribution<float> nd(0.0f, 1.0f);
  Eigen::MatrixXf X(7, 5), G(4, 5);
  for (Eigen::Index i = 0; i < X.size(); ++i) X.data()[i] = nd(rng);
  for (Eigen::Index i = 0; i < G.size(); ++i) G.data()[i] = nd(rng);
  auto loss = [&](const Eigen::MatrixXf& x) { return double((net.apply(x).array() * G.array()).sum()); };
  net.forward(X);
  net.zeroGrads();
  Eigen::MatrixXf dX = net.backward(G);
  CHECK((net.apply(X) - net.forward(X)).cwiseAbs().maxCoeff() == 0.0f);  // apply() is forward() without the cache
  std::vector<std::pair<double, double>> pp, px;
  auto& p = net.params();
  for (size_t i = 0; i < p.size(); ++i) {
    const float x0 = p[i], h = 1e-2f;
    p[i] = x0 + h;
    double lp = loss(X);
    p[i] = x0 - h;
    double lm = loss(X);
    p[i] = x0;
    pp.push_back({net.grads()[i], (lp - lm) / (2 * h)});
  }
  for (Eigen::Index i = 0; i < X.size(); ++i) {
    Eigen::MatrixXf Xp = X, Xm = X;
    Xp.data()[i] += 1e-2f;
    Xm.data()[i] -= 1e-2f;
    px.push_back({dX.data()[i], (loss(Xp) - loss(Xm)) / 2e-2});
  }
  ErrStats sp = relErrors(pp, 1e-2), sx = relErrors(px, 1e-2);
  INFO("params: median " << sp.median << ", within 1e-2 " << sp.within << "; inputs: median " << sx.median << ", within " << sx.within);
  CHECK(sp.median < 1e-3);
  CHECK(sp.within >= 0.97);  // a ReLU kink within h of an input moves a few
  CHECK(sx.median < 1e-3);
  CHECK(sx.within >= 0.97);
}

TEST_CASE("field losses: gradients with respect to the rendered features match finite differences", "[fields][gradients]") {
  fs::path dir = supervisedScene("fields_grad", 4, 32, false);
  DatasetOptions d;
  d.testEvery = 0;
  Dataset ds = loadDataset(dir.string(), d);
  FieldOptions fo;
  fo.channels = 6;
  fo.pairs = 64;
  fo.hidden = 12;
  fo.instanceDim = 5;
  fo.instanceWeight = 0.7;  // both losses carry weight in the check
  RelationFieldObjective obj(ds, dir.string(), fo, 9);
  const View& v = ds.train[0];
  const size_t P = size_t(v.camera.width) * v.camera.height, C = 6;
  std::mt19937 rng(4);
  std::normal_distribution<float> nd(0.0f, 0.5f);
  std::vector<float> feats(P * C), depth(P, 3.0f), alpha(P, 1.0f);
  for (auto& f : feats) f = nd(rng);
  auto loss = [&](const std::vector<float>& f, std::vector<float>* g) {
    std::vector<float> scratch(P * C, 0.0f);
    double L = obj.evaluate(FeatureFrame{v, 0, 700, f, depth, alpha}, g ? *g : scratch, false);
    return L;
  };
  std::vector<float> grad(P * C, 0.0f);
  const double L0 = loss(feats, &grad);
  REQUIRE(L0 > 0);
  std::vector<std::pair<double, double>> pairs;
  for (size_t i = 0; i < grad.size(); ++i) {
    if (grad[i] == 0.0f) continue;  // pixels no pair touched
    std::vector<float> fp = feats, fm = feats;
    const float h = 2e-3f;
    fp[i] += h;
    fm[i] -= h;
    pairs.push_back({grad[i], (loss(fp, nullptr) - loss(fm, nullptr)) / (2 * h)});
  }
  REQUIRE(pairs.size() > 100);
  ErrStats s = relErrors(pairs, 5e-2);
  INFO(pairs.size() << " entries: median rel err " << s.median << ", within 5e-2: " << s.within);
  CHECK(s.median < 1e-2);
  CHECK(s.within >= 0.9);
  fs::remove_all(dir);
}

namespace {
// A linear stand-in for the rasterizer: pixel p's channels are sum_i A(p, i) values_i, A fixed, sparse, nonnegative.
class LinearChannels : public ChannelRenderer {
 public:
  LinearChannels(size_t pixels, size_t gaussians, uint32_t seed) : P_(pixels), N_(gaussians), A_(pixels * gaussians, 0.0f) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (auto& a : A_) a = u(rng) < 0.1f ? u(rng) * 0.3f : 0.0f;
  }
  std::vector<float> render(const std::vector<float>& v, uint32_t C) override {
    C_ = C;
    std::vector<float> out(P_ * C, 0.0f);
    for (size_t p = 0; p < P_; ++p)
      for (size_t i = 0; i < N_; ++i)
        if (float a = A_[p * N_ + i])
          for (uint32_t c = 0; c < C; ++c) out[p * C + c] += a * v[i * C + c];
    return out;
  }
  std::vector<float> backward(const std::vector<float>& g) override {
    std::vector<float> out(N_ * C_, 0.0f);
    for (size_t p = 0; p < P_; ++p)
      for (size_t i = 0; i < N_; ++i)
        if (float a = A_[p * N_ + i])
          for (uint32_t c = 0; c < C_; ++c) out[i * C_ + c] += a * g[p * C_ + c];
    return out;
  }
  PixelBlends blends(const std::vector<uint32_t>& pixels, float minWeight) override {
    PixelBlends b;
    for (uint32_t p : pixels) {
      for (size_t i = 0; i < N_; ++i)
        if (float a = A_[p * N_ + i]; a > 0.0f && a >= minWeight) b.ids.push_back(uint32_t(i)), b.weights.push_back(a);
      b.offsets.push_back(uint32_t(b.ids.size()));
    }
    return b;
  }

 private:
  size_t P_, N_;
  uint32_t C_ = 0;
  std::vector<float> A_;
};
}  // namespace

namespace {
// The conditioned design's gradients with a query sampler, on the linear stand-in.
void checkConditionedGradients(const std::string& sampler) {
  fs::path dir = supervisedScene("fields_grad_cond_" + sampler, 4, 32, false);
  DatasetOptions d;
  d.testEvery = 0;
  Dataset ds = loadDataset(dir.string(), d);
  FieldOptions fo;
  fo.design = "conditioned";
  fo.channels = 6;
  fo.pairs = 64;
  fo.hidden = 12;
  fo.instanceDim = 5;
  fo.queries = 2;
  fo.renderDims = 3;
  fo.querySampler = sampler;
  fo.blendMin = 0.05f;  // some of the stand-in's weights are left out
  RelationFieldObjective obj(ds, dir.string(), fo, 9);
  REQUIRE(obj.decoders().conditioned());
  const View& v = ds.train[0];
  const size_t P = size_t(v.camera.width) * v.camera.height, C = 6, N = 40;
  std::mt19937 rng(4);
  std::normal_distribution<float> nd(0.0f, 0.5f);
  std::vector<float> feats(P * C), depth(P, 3.0f), alpha(P, 1.0f);
  for (auto& f : feats) f = nd(rng);
  GaussianModel m;
  m.featureChannels = uint32_t(C);
  m.resize(N);
  for (auto& x : m.group(ParamGroup::Features)) x = nd(rng);
  for (auto& x : m.group(ParamGroup::Means)) x = nd(rng);
  LinearChannels lin(P, N, 5);
  auto loss = [&](const std::vector<float>& f, const GaussianModel& model, std::vector<float>* g, std::vector<float>* gg) {
    std::vector<float> scratch(P * C, 0.0f), scratchG(N * C, 0.0f);
    FeatureFrame fr{v, 0, 700, f, depth, alpha, &model, &lin, gg ? gg : &scratchG};
    return obj.evaluate(fr, g ? *g : scratch, false);
  };
  std::vector<float> grad(P * C, 0.0f), gradG(N * C, 0.0f);
  const double L0 = loss(feats, m, &grad, &gradG);
  REQUIRE(L0 > 0);
  std::vector<std::pair<double, double>> pairs, pairsG;
  const float h = 2e-3f;
  for (size_t i = 0; i < grad.size(); ++i) {
    if (grad[i] == 0.0f) continue;
    std::vector<float> fp = feats, fm = feats;
    fp[i] += h;
    fm[i] -= h;
    pairs.push_back({grad[i], (loss(fp, m, nullptr, nullptr) - loss(fm, m, nullptr, nullptr)) / (2 * h)});
  }
  for (size_t i = 0; i < gradG.size(); ++i) {
    GaussianModel mp = m, mm = m;
    mp.group(ParamGroup::Features)[i] += h;
    mm.group(ParamGroup::Features)[i] -= h;
    pairsG.push_back({gradG[i], (loss(feats, mp, nullptr, nullptr) - loss(feats, mm, nullptr, nullptr)) / (2 * h)});
  }
  REQUIRE(pairs.size() > 100);
  ErrStats s = relErrors(pairs, 5e-2), sg = relErrors(pairsG, 5e-2);
  INFO("rendered latents: " << pairs.size() << " entries, median rel err " << s.median << ", within 5e-2: " << s.within);
  INFO("Gaussian latents: " << pairsG.size() << " entries, median rel err " << sg.median << ", within 5e-2: " << sg.within);
  CHECK(s.median < 1e-2);
  CHECK(s.within >= 0.9);
  CHECK(sg.median < 1e-2);
  CHECK(sg.within >= 0.9);
  fs::remove_all(dir);
}
}  // namespace

TEST_CASE("conditioned field design, query masks: gradients for the rendered latents and the Gaussians' own match finite differences",
          "[fields][gradients]") {
  checkConditionedGradients("masks");
}

TEST_CASE("conditioned field design, query per pair: gradients for the rendered latents and the Gaussians' own match finite differences",
          "[fields][gradients]") {
  checkConditionedGradients("pairs");
}

namespace {
std::string fileBytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}
FitOptions fieldFit(int steps, uint32_t C) {
  FitOptions o;
  o.steps = steps;
  o.featureChannels = C;
  o.checkpointEvery = 0;
  o.logEvery = 1000000;
  return o;
}
// A 900-step fit with the fields from step 300 (the fit tests' schedule), in DIR/run.
struct FittedField {
  GaussianModel model;
  FieldDecoders dec;
  FitOptions options;
};
FittedField fitFields(VulkanContext& ctx, const Dataset& ds, const fs::path& dir, const std::string& design = "factorized",
                      int pairs = 4096) {
  FieldOptions fo;
  fo.enabled = true;
  fo.design = design;
  fo.pairs = pairs;
  fo.start = 300;
  RelationFieldObjective obj(ds, dir.string(), fo, 0);
  FittedField f;
  f.options = fieldFit(900, uint32_t(fo.channels));
  Trainer t(ctx, ds, f.options, (dir / "run").string());
  t.setFeatureObjective(&obj);
  t.run();
  REQUIRE(fs::exists(dir / "run" / "fields.bin"));
  f.model = t.model();
  f.dec = FieldDecoders::load((dir / "run" / "fields.bin").string());
  return f;
}
}  // namespace

TEST_CASE("fields on the default scene: relation queries on held-out views beat chance by far", "[fields][fit][slow]") {
  fs::path dir = supervisedScene("fields_fit", 32, 96, true);  // the teacher's default noise
  DatasetOptions d;
  Dataset ds = loadDataset(dir.string(), d);
  REQUIRE(ds.test.size() == 4);
  VulkanContext& ctx = test::gpu();
  const FittedField fit = fitFields(ctx, ds, dir);
  const FitOptions& o = fit.options;
  const FieldDecoders& dec = fit.dec;
  const GaussianModel& model = fit.model;
  HashTextEncoder enc;
  FieldEvalResult r = evaluateRelationQueries(ctx, model, o.shDegree, dec, enc, ds.test, dir.string(), o.background, RelevancyOptions{});
  double psnr = evaluateViews(ctx, model, o.shDegree, ds.test, o.background).meanPsnr;
  WARN("living_room 96x96, 900 steps, fields from 300: " << r.overall.queries << " relation queries, hit@1 " << r.overall.hitAt1
                                                         << " (chance " << r.overall.chance << "), IoU " << r.overall.iou << ", test PSNR "
                                                         << psnr);
  CHECK(r.overall.queries >= 20);
  CHECK(r.overall.hitAt1 >= 0.85);
  CHECK(r.overall.hitAt1 >= r.overall.chance + 0.4);
  CHECK(r.overall.iou >= 0.6);  // measured 0.764 (hit@1 1.0, chance 0.262); 0.517 with the paper's canonical rule and hash-v1
  RelevancyOptions canonical;
  canonical.mode = RelevancyMode::Canonical;
  FieldEvalResult rc = evaluateRelationQueries(ctx, model, o.shDegree, dec, enc, ds.test, dir.string(), o.background, canonical);
  WARN("the canonical rule: hit@1 " << rc.overall.hitAt1 << ", IoU " << rc.overall.iou << " (precision " << rc.overall.precision
                                    << ", recall " << rc.overall.recall << ")");
  CHECK(rc.overall.hitAt1 >= 0.85);
  CHECK(r.overall.iou > rc.overall.iou);  // the vocabulary rule removes the other relations' objects from the maps
  WARN("instance ARI " << r.instanceAri << " over " << r.instanceViews << " views, semantic top-1 " << r.semanticTop1 << " over "
                       << r.semanticInstances << " instances (chance " << r.semanticChance << ")");
  CHECK(r.instanceViews >= 2);
  CHECK(r.instanceAri >= 0.7);
  CHECK(r.semanticTop1 >= 0.9);
  CHECK(psnr >= 25.0);
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(dir);
}

TEST_CASE("conditioned field design (the paper's pair sampler): queries far above chance, no collapse to \"none\"", "[fields][fit][slow]") {
  fs::path dir = supervisedScene("fields_fit_conditioned", 32, 96, true);  // the teacher's default noise
  Dataset ds = loadDataset(dir.string(), DatasetOptions{});
  VulkanContext& ctx = test::gpu();
  const FittedField fit = fitFields(ctx, ds, dir, "conditioned", 1024);  // a quarter of the pairs: CI's time
  REQUIRE(fit.dec.conditioned());
  HashTextEncoder enc;
  FieldEvalResult r = evaluateRelationQueries(ctx, fit.model, fit.options.shDegree, fit.dec, enc, ds.test, dir.string(),
                                              fit.options.background, RelevancyOptions{});
  size_t mapped = 0;  // queries whose map (relevancy > 0.5) reaches a true answer
  for (const auto& q : r.queries) mapped += q.recall > 0;
  WARN("conditioned, living_room 96x96, 900 steps, fields from 300, 1024 pairs: "
       << r.overall.queries << " queries, hit@1 " << r.overall.hitAt1 << " (chance " << r.overall.chance << "), IoU " << r.overall.iou
       << ", maps reaching an answer " << mapped);
  CHECK(r.overall.queries >= 20);
  CHECK(r.overall.hitAt1 >= r.overall.chance + 0.4);
  CHECK(r.overall.hitAt1 >= 0.8);
  CHECK(r.overall.iou >= 0.4);
  CHECK(double(mapped) >= 0.8 * double(r.queries.size()));
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(dir);
}

namespace {
// The goals on each authored scene, with and without teacher noise, at a size CI affords (32 views of
// 128x128, 900 steps; the main job's 192x192 / 1500 steps are in docs/fields.md).
// Scene-graph thresholds of one scene test (eval --graph's recalls, the margins over the 2D baselines, the
// segmentation accuracy and IoU over assets/queries/SCENE.json): about 0.1 below what this size measured
// (docs/graphs.md has the numbers at 192x192 and 256x256, higher: at 128x128 the mugs and cups are a few pixels).
struct GraphGoals {
  double objectR5 = 0, predicateR3 = 0, relationshipR50 = 0, overSingle = 0, belowVote = 1;
  double segmentationAccuracy = 0, segmentationIoU = 0;
  double edgePrecision = 0.6;
  double viewsSegmentationAccuracy = 0, viewsSegmentationIoU = 0;  // segmentation with the teacher's views fused
};
void sceneFieldsMeetGoals(const std::string& scene, bool noisy, double hit, double iou, double semantic, const GraphGoals& graph) {
  fs::path dir = supervisedScene("fields_" + scene + (noisy ? "_noise" : "_clean"), 32, 128, noisy, scene);
  Dataset ds = loadDataset(dir.string(), DatasetOptions{});
  VulkanContext& ctx = test::gpu();
  const FittedField fit = fitFields(ctx, ds, dir);
  const FitOptions& o = fit.options;
  const FieldDecoders& dec = fit.dec;
  const GaussianModel& model = fit.model;
  HashTextEncoder enc;
  FieldEvalResult r = evaluateRelationQueries(ctx, model, o.shDegree, dec, enc, ds.test, dir.string(), o.background, RelevancyOptions{});
  std::ostringstream per;
  for (const auto& [p, ps] : r.perPredicate) per << " " << p << " " << ps.hitAt1 << "/" << ps.iou;
  WARN(scene << (noisy ? " (default noise)" : " (no noise)") << ": " << r.overall.queries << " queries, hit@1 " << r.overall.hitAt1
             << ", IoU " << r.overall.iou << ", semantic " << r.semanticTop1 << " (" << r.semanticInstances << "), ARI " << r.instanceAri
             << "; per predicate" << per.str());
  CHECK(r.overall.queries >= 4);  // kitchen: 5 (its objects are small at 128x128)
  CHECK(r.overall.hitAt1 >= hit);
  CHECK(r.overall.iou >= iou);
  CHECK(r.semanticTop1 >= semantic);
  // The scene graph of the same fit (graph's defaults) against the ground truth, beside the 2D-only baselines.
  const std::vector<std::string> classNames = sceneClassVocabulary(dir.string()), predicateNames = scenePredicateVocabulary(dir.string());
  const Vocabulary classes = embedVocabulary(enc, classNames), predicates = embedVocabulary(enc, predicateNames);
  const std::vector<float> lifted = liftedLatents(ctx, model, o.shDegree, o.background, liftingViews(ds.train));
  // graph's defaults: instances from the training views' masks, edges by the fused rule.
  const MaskObservations observed = observeMasks(ctx, model, o.shDegree, o.background, ds.train, dir.string());
  GraphOptions go;
  go.masks = &observed;
  PredictedGraph g = buildSceneGraph(dec, model, enc, classes, predicates, go, &lifted);
  const RelationshipStore store = RelationshipStore::load((dir / "relations" / "store.bin").string());
  const TeacherEvidence evidence =
      liftTeacherAnswers(observed, g.gaussianInstance, instanceIdsOf(g), store, dir.string(), enc, classes, predicateNames);
  keepEdges(g, evidence, predicateNames);
  const GroundTruthGraph gt = loadGroundTruthGraph(dir.string());
  const std::vector<int> truth = gaussianGroundTruth(model, ds.train, dir.string());
  const GraphEvalResult ge = evaluateGraph(g, classNames, predicateNames, gt, truth);
  const GraphEvalResult single =
      evaluateGraph(baselineGraph(evidence, g, classes, predicateNames, BaselineMode::SingleView), classNames, predicateNames, gt, truth);
  const GraphEvalResult vote =
      evaluateGraph(baselineGraph(evidence, g, classes, predicateNames, BaselineMode::Vote), classNames, predicateNames, gt, truth);
  WARN(scene << " graph: " << g.instances.size() << " instances, " << ge.matched << "/" << ge.observable << " objects matched; object R@5 "
             << ge.object.at(5) << ", predicate R@3 " << ge.predicate.at(3) << ", relationship R@50 " << ge.triplet.at(50)
             << " (baselines: one view " << single.triplet.at(50) << ", vote " << vote.triplet.at(50) << "); " << ge.edges.kept
             << " edges kept, precision " << ge.edges.precision() << ", ratio " << ge.edges.ratio());
  CHECK(ge.object.at(5) >= graph.objectR5);
  CHECK(ge.predicate.at(3) >= graph.predicateR3);
  CHECK(ge.triplet.at(50) >= graph.relationshipR50);
  CHECK(ge.triplet.at(50) >= single.triplet.at(50) + graph.overSingle);
  CHECK(ge.triplet.at(50) >= vote.triplet.at(50) - graph.belowVote);
  // The kept edges: mostly right, and not many more than the ground truth has.
  CHECK(ge.edges.precision() >= graph.edgePrecision);
  CHECK(ge.edges.ratio() <= 2.0);
  // Relationship-guided segmentation over the scene's reviewed query file, from the same graph: the field alone
  // (contact by distance) and with the teacher's views fused (what eval --graph and segment answer with). At this
  // size the views help less than they do at 192x192 and 256x256 (docs/graphs.md has both).
  const std::vector<SegmentationQuery> queries =
      loadSegmentationQueries(std::string(SPLATREL_SOURCE_DIR) + "/assets/queries/" + scene + ".json");
  for (const bool withViews : {false, true}) {
    GraphOptions so = go;
    so.evidence = withViews ? &evidence : nullptr;
    std::vector<std::vector<int>> answered;
    std::vector<std::string> errors;
    for (const auto& q : queries) {
      answered.push_back(segmentInstances(g, dec, model, lifted, enc, classes, predicates, q.text, so).kept);
      errors.emplace_back();
    }
    const SegmentationEval se = evaluateSegmentation(g, truth, queries, answered, errors);
    std::ostringstream missed;
    for (const auto& q : se.queries)
      if (!q.correct) missed << " '" << q.text << "'";
    WARN(scene << " segmentation" << (withViews ? " with the teacher's views" : ", the field alone") << ": accuracy " << se.accuracy
               << ", IoU " << se.meanIoU << " over " << se.queries.size() << " queries; missed" << missed.str());
    CHECK(se.accuracy >= (withViews ? graph.viewsSegmentationAccuracy : graph.segmentationAccuracy));
    CHECK(se.meanIoU >= (withViews ? graph.viewsSegmentationIoU : graph.segmentationIoU));
  }
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(dir);
}
}  // namespace

// CI runs the default teacher noise on the kitchen and the office and the clean teacher on the living room; the clean
// kitchen and office (the hidden tag [full], 105 s more) run with `splatrel_tests "[full]"` (README).
TEST_CASE("fields meet the goals on the kitchen with default teacher noise", "[fields][fit][scenes][slow]") {
  sceneFieldsMeetGoals("kitchen", true, 0.80, 0.50, 0.90, GraphGoals{0.70, 0.70, 0.75, 0.15, 0.0, 0.45, 0.40, 0.6, 0.45, 0.35});
}
TEST_CASE("fields meet the goals on the office with default teacher noise", "[fields][fit][scenes][slow]") {
  sceneFieldsMeetGoals("office", true, 0.80, 0.50, 0.90, GraphGoals{0.65, 0.50, 0.50, 0.10, 0.0, 0.62, 0.45, 0.6, 0.50, 0.40});
}
TEST_CASE("fields meet the goals on the kitchen and the office without teacher noise", "[.full][fields][fit][scenes]") {
  sceneFieldsMeetGoals("kitchen", false, 0.90, 0.60, 0.95, GraphGoals{0.65, 0.55, 0.60, 0.0, 0.0, 0.45, 0.35});
  sceneFieldsMeetGoals("office", false, 0.90, 0.60, 0.95, GraphGoals{0.65, 0.50, 0.50, 0.0, 0.0, 0.70, 0.55});
}
TEST_CASE("fields meet the goals on the living room without teacher noise", "[fields][fit][scenes][slow]") {
  sceneFieldsMeetGoals("living_room", false, 0.90, 0.60, 0.95, GraphGoals{0.70, 0.55, 0.55, 0.05, 0.0, 0.55, 0.45, 0.6, 0.45, 0.35});
}

TEST_CASE("fields: same seed gives byte-identical decoders and PLY, a resumed run equals an uninterrupted one, both designs",
          "[fields][determinism][slow]") {
  fs::path dir = supervisedScene("fields_det", 12, 48, true);
  DatasetOptions d;
  d.testEvery = 0;
  Dataset ds = loadDataset(dir.string(), d);
  VulkanContext& ctx = test::gpu();
  for (const std::string design : {"factorized", "conditioned"}) {
    INFO(design);
    FieldOptions fo;
    fo.design = design;
    fo.start = 60;
    fo.pairs = 512;
    FitOptions o = fieldFit(200, uint32_t(fo.channels));
    o.refineStart = 50;
    o.refineEvery = 50;
    auto fit = [&](const fs::path& run, int stopAt, bool resume) {
      RelationFieldObjective obj(ds, dir.string(), fo, 0);
      Trainer t(ctx, ds, o, run.string());
      t.setFeatureObjective(&obj);
      if (resume) REQUIRE(t.resume());
      t.run({}, stopAt);
    };
    const fs::path a = dir / (design + "_a"), b = dir / (design + "_b"), c = dir / (design + "_c");
    fit(a, -1, false);
    fit(b, -1, false);
    CHECK(fileBytes(a / "fields.bin") == fileBytes(b / "fields.bin"));
    CHECK(fileBytes(a / "point_cloud.ply") == fileBytes(b / "point_cloud.ply"));
    o.checkpointEvery = 100;  // a checkpoint after the fields started, interrupted at 150, resumed
    fit(c, 150, false);
    CHECK_FALSE(fs::exists(c / "fields.bin"));
    fit(c, -1, true);
    CHECK(fileBytes(c / "fields.bin") == fileBytes(a / "fields.bin"));
    CHECK(fileBytes(c / "point_cloud.ply") == fileBytes(a / "point_cloud.ply"));
  }
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(dir);
}

TEST_CASE("adjusted Rand index: 1 for the same partition under other names, near 0 for an unrelated one", "[fields]") {
  std::vector<int> a{1, 1, 1, 2, 2, 3, 3, 3, 3}, b{7, 7, 7, 5, 5, 9, 9, 9, 9};
  CHECK(adjustedRandIndex(a, b) == Approx(1.0));
  // The textbook example (Hubert and Arabie's table): {0,0,0,1,1,1} vs {0,0,1,1,2,2} -> 0.2424...
  CHECK(adjustedRandIndex({0, 0, 0, 1, 1, 1}, {0, 0, 1, 1, 2, 2}) == Approx(0.24242424).epsilon(1e-6));
  std::mt19937 rng(3);
  std::vector<int> x(4000), y(4000);
  for (auto& v : x) v = int(rng() % 5);
  for (auto& v : y) v = int(rng() % 5);
  CHECK(std::abs(adjustedRandIndex(x, y)) < 0.02);
  CHECK_THROWS(adjustedRandIndex({1, 2}, {1}));
}

TEST_CASE("Mlp with fixed inputs equals the full network on inputs holding those values", "[fields]") {
  Mlp full({10, 12, 9, 5}, 7);
  std::mt19937 rng(11);
  std::normal_distribution<float> nd;
  for (auto& p : full.params()) p += 0.1f * nd(rng);  // nonzero biases too
  const std::vector<int> rows{2, 7, 3};
  Eigen::VectorXf values(3);
  values << 0.5f, -1.25f, 2.0f;
  Mlp folded = full.withFixedInputs(rows, values);
  REQUIRE(folded.inputs() == 7);
  Eigen::MatrixXf X = Eigen::MatrixXf::Random(10, 40), Xfree(7, 40);
  for (size_t k = 0; k < rows.size(); ++k) X.row(rows[k]).setConstant(values(Eigen::Index(k)));
  for (int r = 0, k = 0; r < 10; ++r)
    if (std::find(rows.begin(), rows.end(), r) == rows.end()) Xfree.row(k++) = X.row(r);
  Eigen::MatrixXf h0, h1, Y;
  folded.applyInto(Xfree, h0, h1, Y);
  CHECK((Y - full.apply(X)).cwiseAbs().maxCoeff() < 1e-4f);
  CHECK((folded.apply(Xfree) - Y).cwiseAbs().maxCoeff() == 0.0f);
  CHECK_THROWS(full.withFixedInputs({2, 2}, Eigen::VectorXf::Zero(2)));
  CHECK_THROWS(full.withFixedInputs({10}, Eigen::VectorXf::Zero(1)));
}

TEST_CASE("relation scorer: the folded decoder agrees with the full one, and the threads do not change the bits", "[fields]") {
  FieldDecoders dec;
  dec.channels = 4;
  dec.textDim = 6;
  dec.center = glm::vec3(0.5f, -0.2f, 1.0f);
  dec.extent = 2.0f;
  dec.relationBasis = spanBasis({{1, 0, 0, 0, 0, 0}, {0, 1, 1, 0, 0, 0}, {0, 0, 0, 1, 0, 2}, {0.5f, 0, 0, 0, 1, 0}}, 8);
  dec.relation = Mlp({dec.relationInputs(), 16, 16, int(dec.relationBasis.rows())}, 3);
  const std::vector<float> phrase{0.2f, 1, 0.9f, 0, 0.1f, 0}, neg1{1, 0, 0, 0, 0, 0}, neg2{0, 0, 0, 1, 0, 2};
  std::mt19937 rng(5);
  std::normal_distribution<float> nd;
  const size_t n = 5000;
  std::vector<float> feats(n * 4), pos(n * 3);
  for (auto& v : feats) v = nd(rng);
  for (auto& v : pos) v = nd(rng);
  QueryPoint q;
  q.position = glm::vec3(0.3f, 0.1f, -0.4f);
  q.feature = {0.5f, -0.3f, 1.0f, 0.2f};
  for (QueryRole role : {QueryRole::Subject, QueryRole::Object}) {
    const RelationTerms terms = relationTerms(dec, "", phrase, {neg1, neg2}, RelevancyMode::Canonical);
    RelationScorer scorer(dec, q, role, terms, 10.0f);
    std::vector<float> one(n), two(n);
    scorer.score(n, feats.data(), 4, pos.data(), nullptr, one.data(), 1);
    scorer.score(n, feats.data(), 4, pos.data(), nullptr, two.data(), 2);
    CHECK(one == two);
    Eigen::MatrixXf X(dec.relationInputs(), Eigen::Index(n));
    for (size_t i = 0; i < n; ++i) {
      const glm::vec3 x(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
      if (role == QueryRole::Subject) dec.relationInput(&feats[4 * i], q.feature.data(), x, q.position, X, Eigen::Index(i));
      else dec.relationInput(q.feature.data(), &feats[4 * i], q.position, x, X, Eigen::Index(i));
    }
    auto ref = relationRelevancyOfInputs(dec, X, terms, 10.0f);
    double worst = 0;
    for (size_t i = 0; i < n; ++i) worst = std::max(worst, double(std::abs(ref[i] - one[i])));
    CHECK(worst < 1e-4);
    // An index list picks the points (a chunk of 3 takes Eigen's small-product path: not the same bits).
    std::vector<size_t> idx{4999, 0, 17};
    std::vector<float> picked(3);
    scorer.score(3, feats.data(), 4, pos.data(), idx.data(), picked.data());
    CHECK(picked[0] == Approx(one[4999]).margin(1e-6));
    CHECK(picked[1] == Approx(one[0]).margin(1e-6));
    CHECK(picked[2] == Approx(one[17]).margin(1e-6));
  }
}

TEST_CASE("query at a world point: the latent of the Gaussians that cover it, empty space is refused", "[fields]") {
  GaussianModel m;
  m.featureChannels = 2;
  m.resize(2);
  const float means[6] = {0, 0, 0, 1, 0, 0};
  std::copy(means, means + 6, m.group(ParamGroup::Means).begin());
  for (size_t i = 0; i < 2; ++i) {
    for (int k = 0; k < 3; ++k) m.group(ParamGroup::LogScales)[3 * i + k] = std::log(0.1f);
    m.group(ParamGroup::Quats)[4 * i] = 1.0f;
    m.group(ParamGroup::OpacityLogits)[i] = 2.0f;
  }
  m.group(ParamGroup::Features) = {1, 0, 0, 1};
  QueryPoint a = queryAtPoint(m, glm::vec3(0.02f, 0, 0));
  CHECK(a.feature[0] == Approx(1.0f));
  CHECK(a.feature[1] == Approx(0.0f).margin(1e-6));
  CHECK(a.position.x == 0.02f);
  // Halfway between two equal Gaussians: both at 5 sigma, outside their 3 sigma support.
  CHECK_THROWS_WITH(queryAtPoint(m, glm::vec3(0.5f, 0, 0)), Catch::Contains("in empty space") && Catch::Contains("0.5 away"));
  // An elongated Gaussian reaches along its long axis: scale 1 along x for the first.
  m.group(ParamGroup::LogScales)[0] = 0.0f;
  QueryPoint b = queryAtPoint(m, glm::vec3(0.5f, 0, 0));
  CHECK(b.feature[0] > 0.99f);
}

TEST_CASE("vocabulary relevancy: sets holding the phrase against the others, canonical for unknown phrases", "[fields]") {
  // A decoder whose output is its input's first K rows (identity layers on nonnegative inputs), so the relation
  // feature is chosen directly; the vocabulary's directions are the basis axes.
  FieldDecoders dec;
  dec.channels = 4;
  dec.textDim = 4;
  dec.relationBasis = Eigen::MatrixXf::Identity(4, 4);
  dec.relation = Mlp({dec.relationInputs(), 4}, 1);
  std::fill(dec.relation.params().begin(), dec.relation.params().end(), 0.0f);
  Eigen::Map<Eigen::MatrixXf> W(dec.relation.params().data(), 4, dec.relationInputs());
  W.leftCols(4).setIdentity();  // y = F_ray
  dec.vocabulary = {"none", "standing on", "higher than, standing on", "lying on"};
  dec.vocabularyCoords = Eigen::MatrixXf::Identity(4, 4);
  const std::vector<float> none{1, 0, 0, 0}, standing{0, 1, 0, 0}, lying{0, 0, 0, 1};
  const std::vector<float> higher{0, 0.7071f, 0.7071f, 0};  // an encoder would put "higher than" elsewhere: here half-way
  auto score = [&](const RelationTerms& t, std::vector<float> r) {
    Eigen::MatrixXf X = Eigen::MatrixXf::Zero(dec.relationInputs(), 1);
    for (int k = 0; k < 4; ++k) X(k, 0) = r[size_t(k)];
    return relationRelevancyOfInputs(dec, X, t, 10.0f)[0];
  };
  const RelationTerms st = relationTerms(dec, "Standing  on", standing, {none}, RelevancyMode::Vocabulary);
  CHECK(st.vocabulary);
  CHECK(st.matched == std::vector<std::string>{"standing on", "higher than, standing on"});
  CHECK(st.positives.cols() == 2);
  CHECK(st.negatives.cols() == 3);         // "none" (canonical), the sets "none" and "lying on"
  CHECK(score(st, {0, 0, 1, 0}) > 0.99f);  // a pair trained as {higher than, standing on} answers "standing on"
  CHECK(score(st, {0, 0, 0, 1}) < 0.01f);  // "lying on" does not
  const RelationTerms hi = relationTerms(dec, "higher than", higher, {none}, RelevancyMode::Vocabulary);
  CHECK(score(hi, {0, 0, 1, 0}) > 0.99f);
  CHECK(score(hi, {0, 1, 0, 0}) < 0.01f);  // "standing on" alone: not higher than
  // Canonical: the phrase against the canonical negatives only; rho = sigmoid(T (cos(r, phrase) - max cos(r, negative))).
  const RelationTerms can = relationTerms(dec, "higher than", higher, {none, lying}, RelevancyMode::Canonical);
  CHECK_FALSE(can.vocabulary);
  CHECK(score(can, {0, 1, 0, 0}) == Approx(1.0f / (1.0f + std::exp(-10.0f * 0.7071f))).epsilon(1e-4));
  CHECK(score(can, {0.6f, 0.8f, 0, 0}) == Approx(1.0f / (1.0f + std::exp(-10.0f * (0.8f * 0.7071f - 0.6f)))).epsilon(1e-4));
  // A phrase the field was not trained on falls back to canonical.
  CHECK_FALSE(relationTerms(dec, "on top of", standing, {none}, RelevancyMode::Vocabulary).vocabulary);
  // The vocabulary goes through fields.bin.
  fs::path dir = test::freshTempDir("vocab_bin");
  dec.instance = Mlp({4, 2}, 2);
  dec.save((dir / "fields.bin").string());
  FieldDecoders back = FieldDecoders::load((dir / "fields.bin").string());
  CHECK(back.vocabulary == dec.vocabulary);
  CHECK(back.vocabularyCoords == dec.vocabularyCoords);
  fs::remove_all(dir);
}
