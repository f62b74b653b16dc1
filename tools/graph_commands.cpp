#include "tools/graph_commands.h"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <chrono>
#include <memory>
#include <set>
#include <fstream>
#include <map>

#include "engine/io/image_io.h"
#include "engine/io/ply_io.h"
#include "engine/raster/splat_rasterizer.h"
#include "fields/graph/baseline_2d.h"
#include "fields/graph/graph_eval.h"
#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/segmentation.h"
#include "fields/scene/scene_graph_drawing.h"
#include "fields/supervision/relationship_store.h"
#include "fields/supervision/supervision_layout.h"
#include "tools/cli_args.h"
#include "tools/relevancy_pictures.h"
#include "tools/run_files.h"
#include "tools/environment.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
// A folder written as a whole: files go to DIR.partial-PID, which replaces DIR at commit().
class StagedDir {
 public:
  explicit StagedDir(const std::string& dir) : dir_(dir), tmp_(dir + ".partial-" + std::to_string(::getpid())) {
    const fs::path parent = fs::path(dir).parent_path();
    if (!parent.empty() && !fs::is_directory(parent))
      throw std::runtime_error("-o " + dir + ": folder " + parent.string() + " does not exist");
    if (fs::exists(dir) && !fs::is_directory(dir)) throw std::runtime_error("-o " + dir + ": exists and is not a folder");
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  ~StagedDir() {
    std::error_code ec;
    if (!done_) fs::remove_all(tmp_, ec);
  }
  std::string path(const std::string& name) const { return (fs::path(tmp_) / name).string(); }
  void commit() {
    const std::string old = dir_ + ".old-" + std::to_string(::getpid());
    if (fs::exists(dir_)) fs::rename(dir_, old);
    fs::rename(tmp_, dir_);
    std::error_code ec;
    fs::remove_all(old, ec);
    done_ = true;
  }

 private:
  std::string dir_, tmp_;
  bool done_ = false;
};

std::string fileSlug(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? char(std::tolower(static_cast<unsigned char>(c))) : '_';
  return o.empty() ? "x" : o;
}
}  // namespace

std::vector<std::string> defaultClassVocabulary(const RunFiles& rf) {
  // Scene datasets: their objects' classes; otherwise the class names the semantic head was trained on (the store's).
  std::vector<std::string> out = sceneClassVocabulary(rf.dataDir);
  if (!out.empty()) return out;
  const std::string storePath = storePathOf(rf);
  RelationshipStore store = RelationshipStore::load(storePath);
  std::set<std::string> seen;
  for (uint32_t c = 0; c < store.classes(); ++c)
    if (seen.insert(store.className(c)).second) out.push_back(store.className(c));
  if (out.empty()) throw std::runtime_error(storePath + ": the store holds no class names: give --classes FILE or --vocab DIR");
  return out;
}

std::vector<std::string> defaultPredicateVocabulary(const FieldDecoders& dec) {
  std::vector<std::string> out = trainedPredicateVocabulary(dec);
  if (out.size() == 1)
    throw std::runtime_error(
        "the field has no trained predicate vocabulary (fitted before it was stored): give --predicates FILE or --vocab DIR");
  return out;
}

RelevancyMode relevancyModeOf(const std::string& name) {
  if (name == "vocabulary") return RelevancyMode::Vocabulary;
  if (name == "canonical") return RelevancyMode::Canonical;
  throw std::runtime_error("--relevancy must be vocabulary or canonical, got '" + name + "'");
}

const options::Table<GraphCommandOptions>& graphOptionTable() {
  using G = GraphCommandOptions;
  using options::number;
  static const options::Table<G> table = [] {
    options::Table<ClusterOptions> cluster = {
        number("--radius", "radius", &ClusterOptions::radius, 0, 1e9, "R",
               "neighbour distance of the modes' split, contact and the class refinement (0: 10x the median nearest-neighbour distance)"),
        number("--min-size", "min_size", &ClusterOptions::minSize, 1, 1e9, "N", "instances with fewer Gaussians are dissolved"),
        number("--min-opacity", "min_opacity", &ClusterOptions::minOpacity, 0, 0.99, "A", "fainter Gaussians take no part in an instance"),
        number("--mix-distance", "mix_distance", &ClusterOptions::mixDistance, 0, 2, "D",
               "border strips whose embedding lies this near two touching instances' mixture are split between them (0: off)"),
        number("--embedding-distance", "embedding_distance", &ClusterOptions::embeddingDistance, 0.01, 2, "D",
               "modes: a Gaussian joins the nearest mode of the instance embedding within this distance"),
    };
    options::Table<MaskAssociationOptions> masks = {
        number("--fragment-gap", "fragment_gap", &MaskAssociationOptions::fragmentGap, -1, 1, "G",
               "masks: stretches of one surface no view links are joined where their boxes come this close, x the larger one's side (< 0: "
               "off)"),
        number("--mask-overlap", "mask_overlap", &MaskAssociationOptions::minOverlap, 0, 1, "F",
               "masks: two masks of different views are linked only where they share at least this share of the smaller one's Gaussians"),
        number("--mask-samples", "mask_samples", &MaskAssociationOptions::samples, 1, 1e9, "N",
               "masks: Gaussians the masks of different views are compared on (spread evenly)"),
        number("--mask-samples-per-mask", "mask_samples_per_mask", &MaskAssociationOptions::samplesPerMask, 0, 1e9, "N",
               "masks: ... and more where a mask has fewer, so that each has about N (a small object's masks link)"),
    };
    options::Table<GraphOptions> graph =
        options::concat(options::lift(cluster, &GraphOptions::cluster), options::lift(masks, &GraphOptions::maskAssociation));
    graph = options::concat(
        graph, {
                   number("--threshold", "threshold", &GraphOptions::edgeThreshold, 0.01, 0.99, "T",
                          "a predicate's score that keeps it as an edge"),
                   number("--field-views", "field_views", &GraphOptions::fieldViews, 0, 1000, "K",
                          "fused rule: the field's score weighs as much as K teacher views of the pair"),
                   number("--top-tags", "top_tags", &GraphOptions::topTags, 1, 1000, "K", "class tags kept per node"),
                   options::flag("--class-split", "class_split", &GraphOptions::splitByClass,
                                 "instances also split where the Gaussians' nearest class changes"),
                   options::unset("--no-class-refine", "class_refine", &GraphOptions::refineByClass,
                                  "keep every Gaussian in its instance (no move to a touching instance of its own class)"),
                   number("--class-refine-gap", "class_refine_gap", &GraphOptions::classRefineGap, 0, 2, "G",
                          "a Gaussian moves to a touching instance of its class where its cosine to it beats its instance's class by G"),
                   options::unset("--no-contact", "contact", &GraphOptions::contactForSupport,
                                  "segmentation: support predicates without the contact rule"),
                   number("--answer-floor", "answer_floor", &GraphOptions::answerFloor, 0, 1, "F",
                          "segmentation: where no candidate passes the threshold, the best one above F answers (>= the threshold: off)"),
               });
    const options::Table<EdgeRuleOptions> edges = {
        options::unset("--no-consistency", "consistency", &EdgeRuleOptions::consistency,
                       "fused rule: the fused scores alone, no consistency rules"),
    };
    const options::Table<G> t = options::concat(options::lift(graph, &G::graph), options::lift(edges, &G::edges));
    return options::concat(
        t,
        {
            options::text("--vocab", "vocab", &G::vocab, "DIR",
                          "classes.txt and relationships.txt (3DSSG style; default: the run's vocabularies)"),
            options::text("--classes", "classes", &G::classes, "FILE",
                          "class names, one per line (default: the scene dataset's, else the store's)"),
            options::text("--predicates", "predicates", &G::predicates, "FILE",
                          "predicates, one per line (default: the field's trained predicates)"),
            options::choice("--edge-rule", "edge_rule", &G::edgeRule, {"fused", "threshold"},
                            "fused: the field's scores fused with the teacher's views of the pair, then the consistency rules; threshold: "
                            "the field alone"),
            options::choice("--instances", "instances", &G::instances, {"auto", "masks", "modes"},
                            "masks: the training views' masks associated across views; modes: the instance embedding's modes; auto: masks "
                            "where there are mask files"),
            options::choice("--latents", "latents", &G::latents, {"lifted", "own"},
                            "lifted: the training renders' latents per Gaussian; own: the Gaussians' own"),
            cli::relevancyOption(&G::relevancy),
            cli::textEncoderOption(&G::textEncoder),
            cli::deviceOption(&G::device),
        });
  }();
  return table;
}

namespace {
// Whether any training frame of DATA has a mask file (no frame list the supervision could come from: none).
bool hasMaskFiles(const std::string& dataDir) {
  try {
    for (const auto& f : supervisionFrames(dataDir))
      if (!f.maskPath.empty()) return true;
  } catch (const std::runtime_error&) {}
  return false;
}

}  // namespace

void observeTrainingMasks(GraphSetup& s) {
  const Dataset ds = loadDataset(s.rf.dataDir, s.rf.dataset);
  VulkanContext ctx(contextOptions(s.device));
  s.masks =
      std::make_shared<MaskObservations>(observeMasks(ctx, s.rf.model, s.rf.shDegree, s.rf.dataset.background, ds.train, s.rf.dataDir));
  s.stage("observe masks");
}

GraphSetup graphSetup(const GraphCommandOptions& o, const std::string& run) {
  if (!o.vocab.empty() && (!o.classes.empty() || !o.predicates.empty()))
    throw cli::UsageError("give --vocab DIR or --classes / --predicates, not both");
  GraphSetup s;
  s.go = o.graph;
  s.edges = o.edges;
  s.edges.threshold = s.go.edgeThreshold;
  s.edges.fieldViews = s.go.fieldViews;
  s.instances = o.instances == "auto" ? "" : o.instances;
  s.edgeRule = o.edgeRule;
  s.latents = o.latents;
  s.device = o.device;
  s.relevancy = o.relevancy;
  s.go.relevancy.mode = relevancyModeOf(s.relevancy);
  if (!o.vocab.empty()) {
    const fs::path v = o.vocab;
    if (!fs::is_directory(v))
      throw std::runtime_error("--vocab " + v.string() + ": not a folder (it holds classes.txt and relationships.txt)");
    s.classNames = readVocabularyFile((v / "classes.txt").string());
    s.predicateNames = readVocabularyFile((v / "relationships.txt").string());
  }
  if (!o.classes.empty()) s.classNames = readVocabularyFile(o.classes);
  if (!o.predicates.empty()) s.predicateNames = readVocabularyFile(o.predicates);
  s.rf = loadRun(run);
  const fs::path fieldsPath = fs::path(run) / "fields.bin";
  s.dec = loadRunFields(s.rf, run);
  if (!s.dec.hasSemantic())
    throw std::runtime_error(fieldsPath.string() + " has no semantic head (its store held no class names): instances cannot be labelled");
  if (s.classNames.empty()) s.classNames = defaultClassVocabulary(s.rf);
  if (s.predicateNames.empty()) s.predicateNames = scenePredicateVocabulary(s.rf.dataDir);
  if (s.predicateNames.empty()) s.predicateNames = defaultPredicateVocabulary(s.dec);
  s.enc = queryTextEncoder(s.dec, o.textEncoder, textEncoderKeyFromEnvironment());
  // masks where the training views have them (the field's own supervision), else modes
  if (s.instances.empty()) s.instances = hasMaskFiles(s.rf.dataDir) ? "masks" : "modes";
  s.stage("load");
  if (s.instances == "masks") {
    observeTrainingMasks(s);
    s.go.masks = s.masks.get();
  }
  return s;
}

void GraphSetup::stage(const std::string& name) {
  const auto now = std::chrono::steady_clock::now();
  stages.push_back({name, std::chrono::duration<double>(now - last).count()});
  last = now;
}

std::string GraphSetup::stagesText() const {
  std::string out;
  char b[96];
  for (const auto& [name, sec] : stages) {
    std::snprintf(b, sizeof b, "%s%s %.2f s", out.empty() ? "" : ", ", name.c_str(), sec);
    out += b;
  }
  return out;
}

namespace {
json stagesJsonOf(const GraphSetup& s) {
  json j = json::object();
  for (const auto& [name, sec] : s.stages) j[name] = sec;
  return j;
}
}  // namespace

std::string storePathOf(const RunFiles& rf) { return relationStorePath(rf.dataDir, rf.options.fields.store); }

void keepGraphEdges(GraphSetup& s, PredictedGraph& g) {
  s.edgeReport = EdgeRuleReport{};
  s.labelsFused = 0;
  s.go.evidence = nullptr;
  s.evidence.reset();
  s.edgeRuleUsed = "threshold";
  const std::string storePath = storePathOf(s.rf);
  if (!fs::exists(storePath)) {
    if (s.edgeRule == "fused")
      std::printf("(no relationship store at %s: the edges are the field's scores above the threshold)\n", storePath.c_str());
    return;
  }
  if (!s.masks) {
    if (!hasMaskFiles(s.rf.dataDir)) return;
    observeTrainingMasks(s);
  }
  const RelationshipStore store = RelationshipStore::load(storePath);
  const Vocabulary classes = embedVocabulary(*s.enc, s.classNames);
  s.evidence = std::make_shared<TeacherEvidence>(
      liftTeacherAnswers(*s.masks, g.gaussianInstance, instanceIdsOf(g), store, s.rf.dataDir, *s.enc, classes, s.predicateNames));
  s.stage("teacher evidence");
  if (s.edgeRule != "fused") return;
  s.labelsFused = fuseLabels(g, *s.evidence, s.classNames, s.edges.fieldViews);
  s.go.evidence = s.evidence.get();
  s.edgeReport = keepEdges(g, *s.evidence, s.predicateNames, s.edges);
  s.edgeRuleUsed = "fused";
  s.stage("edges");
}

PredictedGraph buildGraph(GraphSetup& s, const std::string& run, std::vector<float>* latentsOut) {
  const Vocabulary classes = embedVocabulary(*s.enc, s.classNames), predicates = embedVocabulary(*s.enc, s.predicateNames);
  std::vector<float> lifted;
  if (s.latents == "lifted") {  // the rendered latents of the training views, per Gaussian
    const Dataset ds = loadDataset(s.rf.dataDir, s.rf.dataset);
    VulkanContext ctx(contextOptions(s.device));
    lifted = liftedLatents(ctx, s.rf.model, s.rf.shDegree, s.rf.dataset.background, liftingViews(ds.train));
    s.stage("lift latents");
  }
  PredictedGraph g = buildSceneGraph(s.dec, s.rf.model, *s.enc, classes, predicates, s.go, lifted.empty() ? nullptr : &lifted);
  s.stage("instances and pairs");
  if (latentsOut) *latentsOut = lifted.empty() ? s.rf.model.group(ParamGroup::Features) : lifted;
  if (g.instances.empty())
    throw std::runtime_error(run + ": no instance found (every cluster below --min-size " + std::to_string(s.go.cluster.minSize) + ")");
  keepGraphEdges(s, g);
  return g;
}

SegmentResult segmentWithSetup(GraphSetup& setup, VulkanContext& ctx, const Dataset& ds, const std::string& text) {
  const Vocabulary classes = embedVocabulary(*setup.enc, setup.classNames), predicates = embedVocabulary(*setup.enc, setup.predicateNames);
  std::vector<float> lifted;
  if (setup.latents == "lifted")
    lifted = liftedLatents(ctx, setup.rf.model, setup.rf.shDegree, setup.rf.dataset.background, liftingViews(ds.train));
  // The instances (no pairs), the teacher's views on them, then the answer from both (as eval --graph answers).
  GraphOptions go = setup.go;
  go.pairFilter = [](const GraphInstance&, const GraphInstance&) { return false; };
  PredictedGraph instances =
      buildSceneGraph(setup.dec, setup.rf.model, *setup.enc, classes, predicates, go, lifted.empty() ? nullptr : &lifted);
  keepGraphEdges(setup, instances);
  go.evidence = setup.go.evidence;
  SegmentResult r =
      segmentInstances(instances, setup.dec, setup.rf.model, lifted.empty() ? setup.rf.model.group(ParamGroup::Features) : lifted,
                       *setup.enc, classes, predicates, text, go);
  r.graph = std::move(instances);
  return r;
}

namespace {
struct GraphRunOptions {
  GraphCommandOptions graph;
  std::string output;
  bool split = false, pairs = false;
};

const options::Table<GraphRunOptions>& graphCommandTable() {
  using R = GraphRunOptions;
  static const options::Table<R> table =
      options::concat({options::text("-o", "output", &R::output, "DIR", "the output folder (written as a whole)"),
                       options::flag("--split", "split", &R::split, "also one PLY per instance (DIR/instances)"),
                       options::flag("--pairs", "pairs", &R::pairs,
                                     "pairs.json: every ordered pair's field scores, the views that saw it and what they answered")},
                      options::lift(graphOptionTable(), &R::graph));
  return table;
}
}  // namespace

cli::CommandFlags graphCommandFlags() { return cli::commandFlags(graphCommandTable()); }

int cmdGraph(int argc, char** argv) {
  GraphRunOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, graphCommandTable(), o);
  if (a.positional().size() != 1 || o.output.empty()) throw cli::UsageError("graph takes one RUN and -o DIR");
  const std::string run = a.positional()[0], outDir = o.output;
  GraphSetup setup = graphSetup(o.graph, run);
  const RunFiles& rf = setup.rf;
  const GraphOptions& go = setup.go;
  const std::vector<std::string>& classNames = setup.classNames;
  const std::vector<std::string>& predicateNames = setup.predicateNames;
  const std::string& rel = setup.relevancy;
  const auto& enc = setup.enc;
  StagedDir out(outDir);
  PredictedGraph g = buildGraph(setup, run);
  if (o.pairs) {  // every ordered pair: the field's scores, the teacher's views, the kept edges
    std::map<int, size_t> rowOf;
    for (size_t k = 0; k < g.instances.size(); ++k) rowOf[g.instances[k].id] = k;
    json pj = json::array();
    for (const auto& r : g.pairs) {
      json field = json::object(), kept = json::object(), answered = json::object();
      for (const auto& [p, v] : r.predicates) field[p] = v;
      for (const auto& [p, v] : r.kept) kept[p] = v;
      const PairEvidence* e = setup.evidence ? setup.evidence->find(rowOf[r.subject], rowOf[r.object]) : nullptr;
      if (e)
        for (size_t p = 0; p < predicateNames.size() && p < e->answered.size(); ++p)
          if (e->answered[p]) answered[predicateNames[p]] = e->answered[p];
      pj.push_back({{"subject", r.subject},
                    {"object", r.object},
                    {"field", field},
                    {"views", e ? e->views : 0},
                    {"views_answering", answered},
                    {"kept", kept}});
    }
    writeFileAtomic(
        out.path("pairs.json"),
        json{{"edge_rule", setup.edgeRuleUsed}, {"field_views", setup.edges.fieldViews}, {"threshold", go.edgeThreshold}, {"pairs", pj}}
                .dump(1) +
            "\n");
  }
  const std::string scan = fs::path(run).filename().string();
  for (const auto& [file, text] : graphFiles(graphExport(g, predicateNames, scan, go.edgeThreshold, setup.edgeRuleUsed)))
    writeFileAtomic(out.path(file), text);
  json objs = json::array();
  for (const auto& inst : g.instances)
    objs.push_back({{"id", inst.id},
                    {"class", inst.label()},
                    {"name", inst.label()},
                    {"score", inst.labelScore()},
                    {"bbox_min", {inst.boxMin.x, inst.boxMin.y, inst.boxMin.z}},
                    {"bbox_max", {inst.boxMax.x, inst.boxMax.y, inst.boxMax.z}},
                    {"centroid", {inst.centroid.x, inst.centroid.y, inst.centroid.z}},
                    {"gaussians", inst.gaussians.size()}});
  writeFileAtomic(out.path("objects.json"), json{{"objects", objs}}.dump(2) + "\n");
  std::vector<GraphNode> nodes;
  std::vector<GraphEdge> edges;
  size_t kept = 0;
  for (const auto& inst : g.instances) nodes.push_back({inst.id, std::to_string(inst.id) + " " + inst.label()});
  for (const auto& r : g.pairs)
    for (const auto& [p, s] : g.edgesOf(r)) edges.push_back({r.subject, r.object, p}), ++kept;
  const std::string title = "predicted scene graph: " + scan;
  writeFileAtomic(out.path("scene_graph.svg"), sceneGraphSvg(nodes, edges, title));
  writeFileAtomic(out.path("scene_graph.dot"), sceneGraphDot(nodes, edges, title));
  // Labelled Gaussians: instance_id (0 = none) and class_id (index in the class vocabulary, -1 = none).
  std::vector<float> instanceId(rf.model.count), classId(rf.model.count, -1.0f);
  for (size_t i = 0; i < rf.model.count; ++i) instanceId[i] = float(g.gaussianInstance[i]);
  for (const auto& inst : g.instances) {
    const float c = float(std::find(classNames.begin(), classNames.end(), inst.label()) - classNames.begin());
    for (uint32_t i : inst.gaussians) classId[i] = c;
  }
  writeGaussianPly(out.path("gaussians.ply"), rf.model, rf.shDegree, {{"instance_id", instanceId, true}, {"class_id", classId, true}});
  if (o.split) {
    fs::create_directories(out.path("instances"));
    for (const auto& inst : g.instances) {
      GaussianModel m = rf.model;
      std::vector<uint8_t> keep(m.count, 0);
      for (uint32_t i : inst.gaussians) keep[i] = 1;
      m.compact(keep);
      char name[64];
      std::snprintf(name, sizeof name, "instance_%03d_", inst.id);
      writeGaussianPly(out.path("instances/" + std::string(name) + fileSlug(inst.label()) + ".ply"), m, rf.shDegree);
    }
  }
  setup.stage("write");
  json summary{{"stage_seconds", stagesJsonOf(setup)},
               {"run", run},
               {"instances", g.instances.size()},
               {"ordered_pairs", g.pairs.size()},
               {"edges", kept},
               {"edge_threshold", go.edgeThreshold},
               {"edge_rule", setup.edgeRuleUsed},
               {"edge_rule_removed",
                {{"unseen_pairs", setup.edgeReport.unseenPairs},
                 {"fused_kept", setup.edgeReport.fused},
                 {"same_as_across_labels", setup.edgeReport.sameAsAcrossClasses},
                 {"comparative_conflicts", setup.edgeReport.comparativeConflicts},
                 {"support_cycles", setup.edgeReport.supportCycles},
                 {"support_on_own_part", setup.edgeReport.supportOnOwnPart}}},
               {"field_views", setup.edges.fieldViews},
               {"labels_changed_by_views", setup.labelsFused},
               {"cluster_radius", g.clusterRadius},
               {"instance_rule", setup.instances},
               {"seconds", g.seconds},
               {"classes", classNames},
               {"predicates", predicateNames},
               {"relevancy_rule", rel},
               {"text_encoder", enc->id()},
               {"clustered_gaussians", rf.model.count - size_t(std::count(g.gaussianInstance.begin(), g.gaussianInstance.end(), 0))},
               {"gaussians", rf.model.count}};
  writeFileAtomic(out.path("graph.json"), summary.dump(2) + "\n");
  out.commit();
  std::printf(
      "%zu instances (%zu of %zu Gaussians, cluster radius %.3g), %zu edges (%s rule, threshold %.2f) over %zu ordered pairs, %.2f s -> "
      "%s\n",
      g.instances.size(), size_t(summary["clustered_gaussians"]), rf.model.count, g.clusterRadius, kept, setup.edgeRuleUsed.c_str(),
      go.edgeThreshold, g.pairs.size(), g.seconds, outDir.c_str());
  std::printf("stages: %s\n", setup.stagesText().c_str());
  for (const auto& inst : g.instances)
    std::printf("  %3d %-16s %.2f  %6zu Gaussians\n", inst.id, inst.label().c_str(), inst.labelScore(), inst.gaussians.size());
  return 0;
}

namespace {
// The per-predicate table of eval --graph: the recalls over each predicate's ground-truth relationships, then its
// kept edges ("-": none to divide by); printed, and returned as graph_eval.json's per_predicate.
json perPredicateTable(const GraphEvalResult& r) {
  std::printf("%-16s %8s %8s %8s %9s %9s %6s %9s %7s\n", "predicate", "triples", "R@3", "R@5", "R@50", "R@100", "kept", "precision",
              "ratio");
  auto orDash = [](bool ok, double v) {
    char b[32] = "-";
    if (ok) std::snprintf(b, sizeof b, "%.3f", v);
    return std::string(b);
  };
  auto orNull = [](bool ok, double v) { return ok ? json(v) : json(nullptr); };
  json per = json::object();
  for (const auto& [p, e] : r.edgesPer) {
    auto pr = r.predicatePer.find(p);
    const RecallRow row = pr != r.predicatePer.end() ? pr->second : RecallRow{},
                    t = pr != r.predicatePer.end() ? r.tripletPer.at(p) : RecallRow{};
    std::printf("%-16s %8d %8.3f %8.3f %9.3f %9.3f %6d %9s %7s\n", p.c_str(), row.total, row.at(3), row.at(5), t.at(50), t.at(100), e.kept,
                orDash(e.kept > 0, e.precision()).c_str(), orDash(e.truth > 0, e.ratio()).c_str());
    per[p] = {{"triples", row.total},
              {"predicate_r3", row.at(3)},
              {"predicate_r5", row.at(5)},
              {"relationship_r50", t.at(50)},
              {"relationship_r100", t.at(100)},
              {"edges_kept", e.kept},
              {"edges_correct", e.correct},
              {"edge_precision", orNull(e.kept > 0, e.precision())},
              {"edge_ratio", orNull(e.truth > 0, e.ratio())}};
  }
  return per;
}

// Each segmentation query of the file answered from graph g (a query the parser refuses scores 0 with its error);
// printed, and returned as graph_eval.json's segmentation.
json segmentationProtocol(const GraphSetup& setup, const PredictedGraph& g, const std::vector<float>& latents,
                          const std::vector<int>& truth, const Vocabulary& classes, const std::vector<SegmentationQuery>& queries,
                          const std::vector<std::string>& negatives, const std::string& queriesFile, const GraphEvalOptions& eo) {
  const Vocabulary predicates = embedVocabulary(*setup.enc, setup.predicateNames);
  std::vector<std::vector<int>> answered;
  std::vector<std::string> errors;
  // One relationship head for all queries: they ask about the same instances, often the same ones.
  const std::unique_ptr<InstanceRelations> field =
      fieldInstanceRelations(g, setup.dec, setup.rf.model, latents, *setup.enc, predicates, setup.go);
  // The instances answered, or none with the parser's or the noun matcher's refusal in `error`.
  auto answer = [&](const std::string& text, std::string& error) -> std::vector<int> {
    try {
      return segmentInstances(g, setup.dec, setup.rf.model, latents, *setup.enc, classes, predicates, text, setup.go, field.get()).kept;
    } catch (const std::runtime_error& e) {
      error = e.what();
      return {};
    }
  };
  for (const auto& q : queries) {
    errors.emplace_back();
    answered.push_back(answer(q.text, errors.back()));
  }
  const SegmentationEval se = evaluateSegmentation(g, truth, queries, answered, errors, eo);
  std::printf("\nsegmentation (%s): accuracy %.3f, mean IoU %.3f over %zu queries (%.3f over the %d whose answers all have an instance)\n",
              queriesFile.c_str(), se.accuracy, se.meanIoU, se.queries.size(), se.reachableAccuracy, se.reachable);
  json list = json::array();
  for (const auto& q : se.queries) {
    std::string ans, got;
    for (int x : q.answers) ans += (ans.empty() ? "" : ",") + std::to_string(x);
    for (int x : q.objects) got += (got.empty() ? "" : ",") + std::to_string(x);
    std::string unreachable;
    for (const auto& u : q.unreachable) unreachable += (unreachable.empty() ? "  (answer " : ", ") + u;
    if (!unreachable.empty()) unreachable += ")";
    std::printf("  %-44s answers %-10s got %-12s IoU %.2f %s%s%s\n", q.text.c_str(), ans.c_str(), got.empty() ? "-" : got.c_str(), q.iou,
                q.correct ? "ok" : "", q.error.empty() ? "" : ("  (" + q.error + ")").c_str(), unreachable.c_str());
    list.push_back({{"text", q.text},
                    {"answers", q.answers},
                    {"instances", q.instances},
                    {"objects", q.objects},
                    {"iou", q.iou},
                    {"correct", q.correct},
                    {"error", q.error},
                    {"unreachable", q.unreachable}});
  }
  // Queries with no true answer: any answer is a false one (a refusal answers nothing).
  json falseAnswers = json::array();
  for (const auto& text : negatives) {
    std::string refused;
    const std::vector<int> got = answer(text, refused);
    if (!got.empty()) falseAnswers.push_back({{"text", text}, {"instances", got}});
  }
  if (!negatives.empty()) {
    std::printf("queries without a true answer: %zu of %zu answered (each a false answer)\n", falseAnswers.size(), negatives.size());
    for (const auto& f : falseAnswers) std::printf("  %s: %s\n", f["text"].get<std::string>().c_str(), f["instances"].dump().c_str());
  }
  return {{"queries_file", queriesFile},
          {"accuracy", se.accuracy},
          {"mean_iou", se.meanIoU},
          {"reachable", se.reachable},
          {"reachable_accuracy", se.reachableAccuracy},
          {"queries", list},
          {"negatives", negatives.size()},
          {"negatives_answered", falseAnswers.size()},
          {"false_answers", falseAnswers}};
}
}  // namespace

int evalGraph(const std::string& run, const GraphCommandOptions& options, const std::string& queriesFile) {
  GraphSetup setup = graphSetup(options, run);
  const std::string& data = setup.rf.dataDir;
  if (!fs::exists(fs::path(data) / "relationships.json"))
    throw std::runtime_error(data + ": no relationships.json: the graph protocol needs a scene dataset's ground truth (splatrel scene)");
  const std::vector<SegmentationQuery> segQueries =
      !queriesFile.empty() ? loadSegmentationQueries(queriesFile) : std::vector<SegmentationQuery>{};
  const std::vector<std::string> negatives = !queriesFile.empty() ? loadNegativeQueries(queriesFile) : std::vector<std::string>{};
  const GroundTruthGraph gt = loadGroundTruthGraph(data);
  for (const auto& q : segQueries)
    for (int id : q.answers)
      if (!gt.classOf.count(id))
        throw std::runtime_error(queriesFile + ": '" + q.text + "': answer " + std::to_string(id) + " is no object of " + data +
                                 "/relationships.json");
  const Dataset ds = loadDataset(data, setup.rf.dataset);
  const std::vector<int> truth = gaussianGroundTruth(setup.rf.model, ds.train, data);
  setup.stage("ground truth");
  std::vector<float> latents;
  const PredictedGraph g = buildGraph(setup, run, &latents);
  GraphEvalOptions eo;
  const GraphEvalResult r = evaluateGraph(g, setup.classNames, setup.predicateNames, gt, truth, eo);
  // The 2D-only baselines on the same instances, from the store's teacher answers (the evidence the edges used).
  if (!setup.evidence) throw std::runtime_error(data + ": the 2D baselines need the training views' masks and " + storePathOf(setup.rf));
  const TeacherEvidence& evidence = *setup.evidence;
  const Vocabulary classes = embedVocabulary(*setup.enc, setup.classNames);
  const PredictedGraph single = baselineGraph(evidence, g, classes, setup.predicateNames, BaselineMode::SingleView, setup.go.edgeThreshold);
  const PredictedGraph vote = baselineGraph(evidence, g, classes, setup.predicateNames, BaselineMode::Vote, setup.go.edgeThreshold);
  const GraphEvalResult rs = evaluateGraph(single, setup.classNames, setup.predicateNames, gt, truth, eo);
  const GraphEvalResult rv = evaluateGraph(vote, setup.classNames, setup.predicateNames, gt, truth, eo);
  // The scores behind the kept edges: the field fused with the same views (edge_rules.h).
  const GraphEvalResult rf = evaluateGraph(withFusedScores(g, evidence, setup.predicateNames, setup.edges.fieldViews), setup.classNames,
                                           setup.predicateNames, gt, truth, eo);
  setup.stage("protocol and baselines");
  std::printf(
      "ground truth: %d objects (%d observable: >= %d labelled Gaussians; %d matched to an instance), %d relationships (%d observable, %d "
      "with both matched)\n",
      r.objects, r.observable, eo.minGaussians, r.matched, r.triples, r.triplesObservable, r.triplesMatched);
  std::printf("prediction: %zu instances (%.2f x the observable objects), %zu ordered pairs, %.2f s\n", g.instances.size(), r.instanceRatio,
              g.pairs.size(), g.seconds);
  std::printf("edges (%s rule, threshold %.2f): %d kept (%.2f x the %d ground-truth relationships), %d correct: precision %.3f\n",
              setup.edgeRuleUsed.c_str(), setup.go.edgeThreshold, r.edges.kept, r.edges.ratio(), r.edges.truth, r.edges.correct,
              r.edges.precision());
  for (const auto& u : r.unmatched) {
    if (u.bestInstance)
      std::printf("  unmatched: object %d (%s, %zu Gaussians): most in instance %d (IoU %.2f), whose majority is object %d (%s)\n",
                  u.object, gt.classOf.at(u.object).c_str(), u.gaussians, u.bestInstance, u.iou, u.instanceMajority,
                  gt.classOf.count(u.instanceMajority) ? gt.classOf.at(u.instanceMajority).c_str() : "-");
    else
      std::printf("  unmatched: object %d (%s, %zu Gaussians): in no instance\n", u.object, gt.classOf.at(u.object).c_str(), u.gaussians);
  }
  const json per = perPredicateTable(r);
  std::printf("%-16s %8d %8.3f %8.3f %9.3f %9.3f %6d %9.3f %7.3f\n", "overall", r.predicate.total, r.predicate.at(3), r.predicate.at(5),
              r.triplet.at(50), r.triplet.at(100), r.edges.kept, r.edges.precision(), r.edges.ratio());
  std::printf("objects: R@5 %.3f, R@10 %.3f over %d observable objects\n", r.object.at(5), r.object.at(10), r.object.total);
  std::printf("\n%-28s %8s %8s %8s %8s %8s %8s %9s %10s\n", "graph (same instances)", "obj R@5", "obj R@10", "pred R@3", "pred R@5",
              "rel R@50", "rel R@100", "edge prec", "edge ratio");
  auto row = [](const char* name, const GraphEvalResult& x) {
    std::printf("%-28s %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f %9.3f %10.3f\n", name, x.object.at(5), x.object.at(10), x.predicate.at(3),
                x.predicate.at(5), x.triplet.at(50), x.triplet.at(100), x.edges.precision(), x.edges.ratio());
  };
  row("relationship field", r);
  row("field + views (fused)", rf);
  row("2D baseline, one view", rs);
  row("2D baseline, vote of views", rv);
  if (!r.missingClasses.empty())
    std::printf("(ground-truth classes not in the class vocabulary count as misses: %zu)\n", r.missingClasses.size());
  if (!r.missingPredicates.empty())
    std::printf("(ground-truth predicates not in the predicate vocabulary count as misses: %zu)\n", r.missingPredicates.size());
  // Relationship-guided segmentation over the query file, answered from the same graph.
  json seg = nullptr;
  if (!segQueries.empty()) {
    seg = segmentationProtocol(setup, g, latents, truth, classes, segQueries, negatives, queriesFile, eo);
    setup.stage("segmentation");
  }
  auto summaryOf = [](const GraphEvalResult& x) {
    return json{{"object_r5", x.object.at(5)},       {"object_r10", x.object.at(10)},        {"predicate_r3", x.predicate.at(3)},
                {"predicate_r5", x.predicate.at(5)}, {"relationship_r50", x.triplet.at(50)}, {"relationship_r100", x.triplet.at(100)},
                {"edges_kept", x.edges.kept},        {"edges_correct", x.edges.correct},     {"edge_precision", x.edges.precision()},
                {"edge_ratio", x.edges.ratio()}};
  };
  json match = json::object();
  for (const auto& [o, i] : r.matchOf) match[std::to_string(o)] = i;
  json out{{"objects",
            {{"total", r.objects}, {"observable", r.observable}, {"matched", r.matched}, {"r5", r.object.at(5)}, {"r10", r.object.at(10)}}},
           {"predicates", {{"triples", r.predicate.total}, {"r3", r.predicate.at(3)}, {"r5", r.predicate.at(5)}}},
           {"relationships", {{"triples", r.triplet.total}, {"r50", r.triplet.at(50)}, {"r100", r.triplet.at(100)}}},
           {"relationships_total", r.triples},
           {"relationships_matched", r.triplesMatched},
           {"per_predicate", per},
           {"match", match},
           {"missing_classes", r.missingClasses},
           {"missing_predicates", r.missingPredicates},
           {"instances", g.instances.size()},
           {"instance_ratio", r.instanceRatio},
           {"edges",
            {{"threshold", setup.go.edgeThreshold},
             {"rule", setup.edgeRuleUsed},
             {"field_views", setup.edges.fieldViews},
             {"kept", r.edges.kept},
             {"correct", r.edges.correct},
             {"truth", r.edges.truth},
             {"precision", r.edges.precision()},
             {"ratio", r.edges.ratio()}}},
           {"classes", setup.classNames},
           {"predicates", setup.predicateNames},
           {"relevancy_rule", setup.relevancy},
           {"seconds", g.seconds},
           {"latents", setup.latents},
           {"instance_rule", setup.instances},
           {"segmentation", seg},
           {"field", summaryOf(r)},
           {"field_fused", summaryOf(rf)},
           {"baseline_single_view", summaryOf(rs)},
           {"baseline_vote", summaryOf(rv)}};
  out["stage_seconds"] = stagesJsonOf(setup);
  writeFileAtomic((fs::path(run) / "graph_eval.json").string(), out.dump(2) + "\n");
  std::printf("stages: %s\n", setup.stagesText().c_str());
  return 0;
}

std::vector<float> renderChannel(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                                 const Camera& cam, const std::vector<float>& values, std::vector<float>* rgb) {
  GaussianModel m = model;
  m.featureChannels = 1;
  m.group(ParamGroup::Features) = values;
  SplatRasterizer raster(ctx, 1);
  GaussianDeviceArrays dev(ctx, "segment.");
  dev.upload(m);
  raster.forward(cam, dev, m.count, shDegree, background);
  const std::vector<float> rgbt = raster.readRgbT(), f = raster.readFeatures();
  std::vector<float> out(f.size(), 0.0f);
  if (rgb) rgb->resize(f.size() * 3);
  for (size_t p = 0; p < f.size(); ++p) {
    const float a = 1.0f - rgbt[p * 4 + 3];
    out[p] = a >= 0.5f ? f[p] / a : 0.0f;
    if (rgb)
      for (int k = 0; k < 3; ++k) (*rgb)[p * 3 + size_t(k)] = rgbt[p * 4 + size_t(k)];
  }
  return out;
}

namespace {
struct SegmentRunOptions {
  GraphCommandOptions graph;
  std::string output, split = "test";
  std::vector<std::string> views;
};

const options::Table<SegmentRunOptions>& segmentCommandTable() {
  using R = SegmentRunOptions;
  static const options::Table<R> table = options::concat(
      {options::text("-o", "output", &R::output, "DIR", "the output folder (written as a whole)"),
       options::list("--view", "views", &R::views, "I", "the view of --split its mask and picture are drawn in (default: 0)"),
       options::choice("--split", "split", &R::split, {"test", "train"}, "the split --view counts in")},
      options::lift(graphOptionTable(), &R::graph));
  return table;
}
}  // namespace

cli::CommandFlags segmentCommandFlags() { return cli::commandFlags(segmentCommandTable()); }

namespace {
// The views --view names (the split's first where none), checked against the split.
std::vector<long> segmentViews(const std::vector<std::string>& given, const std::vector<View>& views, const std::string& split) {
  std::vector<long> viewIds;
  for (const auto& v : given) {
    char* end = nullptr;
    const long i = std::strtol(v.c_str(), &end, 10);
    if (!end || *end || i < 0 || size_t(i) >= views.size())
      throw std::runtime_error("--view " + v + " is out of range: the " + split + " split has " + std::to_string(views.size()) + " views");
    viewIds.push_back(i);
  }
  if (viewIds.empty() && !views.empty()) viewIds.push_back(0);
  return viewIds;
}

// Per view: the answer's mask (16-bit PNG) and a picture of the render with the answer and its partners tinted.
json segmentPictures(VulkanContext& ctx, const GraphSetup& setup, const std::vector<View>& views, const std::vector<long>& viewIds,
                     const std::string& split, const std::vector<float>& mask, const std::vector<float>& objects, StagedDir& out) {
  json viewsJson = json::array();
  for (long vi : viewIds) {
    const Camera& cam = views[size_t(vi)].camera;
    std::vector<float> rgb;
    const std::vector<float> m2 = renderChannel(ctx, setup.rf.model, setup.rf.shDegree, setup.rf.dataset.background, cam, mask, &rgb);
    const std::vector<float> o2 = renderChannel(ctx, setup.rf.model, setup.rf.shDegree, setup.rf.dataset.background, cam, objects, nullptr);
    const size_t P = m2.size();
    std::vector<uint16_t> bits(P);
    size_t on = 0;
    for (size_t p = 0; p < P; ++p) {
      bits[p] = m2[p] > 0.5f ? 65535 : 0;
      on += m2[p] > 0.5f;
    }
    const Image pic = tintedAnswer(Image{cam.width, cam.height, 3, rgb}, m2, o2);
    char name[64];
    std::snprintf(name, sizeof name, "%s_%03ld", split.c_str(), vi);
    savePng16(out.path(std::string("mask_") + name + ".png"), cam.width, cam.height, 1, bits);
    savePng(out.path(std::string("picture_") + name + ".png"), pic);
    viewsJson.push_back({{"split", split},
                         {"view", vi},
                         {"camera", cam.name},
                         {"mask", std::string("mask_") + name + ".png"},
                         {"picture", std::string("picture_") + name + ".png"},
                         {"mask_pixels", on}});
  }
  return viewsJson;
}

// segment.json: the text as parsed, the classes taken, every candidate's score and the answer.
json segmentJson(const SegmentResult& r, const std::string& text, const GraphSetup& setup, double seconds, const json& viewsJson) {
  json cands = json::array();
  for (const auto& c : r.candidates)
    cands.push_back({{"instance", c.instance}, {"class", c.label}, {"score", c.score}, {"best_partner", c.bestObject}, {"kept", c.kept}});
  json j{{"text", text},
         {"parsed",
          {{"subject", r.query.subject},
           {"relation", r.query.predicateText},
           {"predicates", r.query.predicates},
           {"object", r.query.object},
           {"relation_match", r.query.predicateScore},
           {"answer_role", r.query.answer == QueryRole::Subject ? "subject" : "object"},
           {"other_partner", r.query.otherPartner}}},
         {"subject_class", r.subjectClass},
         {"object_class", r.objectClass},
         {"subject_match", r.subjectMatch},
         {"object_match", r.objectMatch},
         {"object_instances", r.objectInstances},
         {"partner_instances", r.partnerInstances},
         {"evidence", setup.go.evidence ? "teacher views fused" : "field alone"},
         {"candidates", cands},
         {"answer", r.kept},
         {"threshold", setup.go.edgeThreshold},
         {"answer_floor", setup.go.answerFloor},
         {"answer_below_threshold", r.belowThreshold},
         {"seconds", seconds},
         {"views", viewsJson},
         {"instances", r.graph.instances.size()}};
  return j;
}

void printSegment(const SegmentResult& r, const std::string& text, double seconds, const std::string& outDir) {
  std::printf(
      "'%s': subject %s, relation '%s' (%s), object %s (%zu instances), the answer is the %s: answer", text.c_str(),
      r.subjectClass.empty() ? "(any)" : r.subjectMatch.c_str(), r.query.predicateText.c_str(),
      [&] {
        std::string p;
        for (const auto& x : r.query.predicates) p += (p.empty() ? "" : " | ") + x;
        return p;
      }()
          .c_str(),
      r.objectClass.empty() ? "(any)" : r.objectMatch.c_str(), r.objectInstances.size(),
      r.query.answer == QueryRole::Subject ? "subject" : "object");
  if (r.kept.empty()) std::printf(" none");
  for (int id : r.kept) std::printf(" %d", id);
  if (r.belowThreshold) std::printf(" (the best candidate, below the threshold)");
  std::printf(" (%.2f s) -> %s\n", seconds, outDir.c_str());
  for (const auto& c : r.candidates)
    std::printf("  %3d %-16s %.3f (partner %d)%s\n", c.instance, c.label.c_str(), c.score, c.bestObject, c.kept ? "  kept" : "");
}
}  // namespace

int cmdSegment(int argc, char** argv) {
  SegmentRunOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, segmentCommandTable(), o);
  if (a.positional().size() != 2 || o.output.empty())
    throw cli::UsageError("segment takes RUN, the query TEXT (like \"the picture hanging on the wall\") and -o DIR");
  const std::string run = a.positional()[0], text = a.positional()[1], outDir = o.output;
  if (text.find_first_not_of(" \t") == std::string::npos) throw cli::UsageError("the query text is empty");
  const std::string split = o.split;
  for (const auto& v : o.views)
    if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos)
      throw cli::UsageError("flag --view expects an integer, got '" + v + "'");
  GraphSetup setup = graphSetup(o.graph, run);
  const Dataset ds = loadDataset(setup.rf.dataDir, setup.rf.dataset);
  const auto& views = split == "test" ? ds.test : ds.train;
  const std::vector<long> viewIds = segmentViews(o.views, views, split);
  const Vocabulary classes = embedVocabulary(*setup.enc, setup.classNames), predicates = embedVocabulary(*setup.enc, setup.predicateNames);
  // Everything that can be refused is checked before the work: the text must parse and its nouns name classes.
  parseRelationQuery(text, *setup.enc, predicates);
  const auto t0 = std::chrono::steady_clock::now();
  VulkanContext ctx(contextOptions(setup.device));
  SegmentResult r = segmentWithSetup(setup, ctx, ds, text);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  StagedDir out(outDir);
  const size_t N = setup.rf.model.count;
  std::vector<float> mask(N, 0.0f), objects(N, 0.0f);
  std::set<int> kept(r.kept.begin(), r.kept.end()), objs(r.partnerInstances.begin(), r.partnerInstances.end());
  for (size_t i = 0; i < N; ++i) {
    mask[i] = kept.count(r.graph.gaussianInstance[i]) ? 1.0f : 0.0f;
    objects[i] = objs.count(r.graph.gaussianInstance[i]) ? 1.0f : 0.0f;
  }
  writeGaussianPly(out.path("gaussians.ply"), setup.rf.model, setup.rf.shDegree,
                   {{"segment", mask},
                    {"instance_id",
                     [&] {
                       std::vector<float> v(N);
                       for (size_t i = 0; i < N; ++i) v[i] = float(r.graph.gaussianInstance[i]);
                       return v;
                     }(),
                     true}});
  const json viewsJson = segmentPictures(ctx, setup, views, viewIds, split, mask, objects, out);
  const json j = segmentJson(r, text, setup, seconds, viewsJson);
  writeFileAtomic(out.path("segment.json"), j.dump(2) + "\n");
  out.commit();
  printSegment(r, text, seconds, outDir);
  return 0;
}

}  // namespace splatrel
