#include "tools/field_commands.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <algorithm>
#include <chrono>
#include <map>
#include <set>
#include <tuple>
#include <sstream>

#include "engine/io/dataset.h"
#include "engine/io/image_io.h"
#include "engine/io/ply_io.h"
#include "fields/field_eval.h"
#include "fields/field_query.h"
#include "fields/scene/scene_truth.h"
#include "fields/supervision/class_match.h"
#include "fields/supervision/set_of_mark.h"
#include "tools/cli_args.h"
#include "tools/graph_commands.h"
#include "tools/relevancy_pictures.h"
#include "tools/run_files.h"
#include "tools/environment.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

int evalFields(const std::string& run, const std::string& device, const std::string& textEncoder, const std::string& relevancy) {
  RunFiles rf = loadRun(run);
  FieldDecoders dec = loadRunFields(rf, run);
  if (!hasSceneGroundTruth(rf.dataDir))
    throw std::runtime_error(
        rf.dataDir + ": no ground truth for the field protocol (relationships.json and instance maps, as `splatrel scene` writes them)");
  Dataset ds = loadDataset(rf.dataDir, rf.dataset);
  if (ds.test.empty()) throw std::runtime_error(rf.dataDir + ": no held-out views to evaluate (fit with --test-every N)");
  auto enc = queryTextEncoder(dec, textEncoder, textEncoderKeyFromEnvironment());
  VulkanContext ctx(contextOptions(device));
  RelevancyOptions ro;
  ro.mode = relevancyModeOf(relevancy);
  FieldEvalResult r = evaluateRelationQueries(ctx, rf.model, rf.shDegree, dec, *enc, ds.test, rf.dataDir, rf.dataset.background, ro);
  std::printf("%-16s %8s %8s %8s %10s %8s %8s\n", "predicate", "queries", "hit@1", "IoU", "precision", "recall", "chance");
  json per = json::object();
  for (const auto& [p, s] : r.perPredicate) {
    std::printf("%-16s %8d %8.3f %8.3f %10.3f %8.3f %8.3f\n", p.c_str(), s.queries, s.hitAt1, s.iou, s.precision, s.recall, s.chance);
    per[p] = {{"queries", s.queries},     {"hit_at_1", s.hitAt1}, {"iou", s.iou},
              {"precision", s.precision}, {"recall", s.recall},   {"chance_hit_at_1", s.chance}};
  }
  std::printf("%-16s %8d %8.3f %8.3f %10.3f %8.3f %8.3f   (%zu test views, %.1f s; chance: hit@1 of a random pick)\n", "overall",
              r.overall.queries, r.overall.hitAt1, r.overall.iou, r.overall.precision, r.overall.recall, r.overall.chance, ds.test.size(),
              r.seconds);
  json sem = nullptr;
  if (r.semanticTop1 >= 0) {
    std::printf("semantic top-1: %.3f over %d visible instances (chance %.3f)\n", r.semanticTop1, r.semanticInstances, r.semanticChance);
    json pc = json::object();
    for (const auto& [c, v] : r.semanticPerClass) pc[c] = {{"correct", v.first}, {"instances", v.second}};
    sem = {{"top1", r.semanticTop1}, {"instances", r.semanticInstances}, {"chance", r.semanticChance}, {"per_class", pc}};
  } else {
    std::printf("semantic top-1: the field has no semantic head (its store held no class names: rebuild it with splatrel supervise)\n");
  }
  std::printf(
      "instance separation: adjusted Rand index %.3f (k-means of the rendered instance embeddings, k = visible instances, mean of %d "
      "views)\n",
      r.instanceAri, r.instanceViews);
  json q = json::array();
  for (const auto& s : r.queries)
    q.push_back({{"view", s.view},
                 {"predicate", s.predicate},
                 {"role", s.role == QueryRole::Subject ? "subject" : "object"},
                 {"clicked", s.clicked},
                 {"answers", s.answers},
                 {"top", s.top},
                 {"hit", s.hit},
                 {"iou", s.iou},
                 {"precision", s.precision},
                 {"recall", s.recall}});
  json out{
      {"relation_queries",
       {{"overall",
         {{"queries", r.overall.queries},
          {"hit_at_1", r.overall.hitAt1},
          {"iou", r.overall.iou},
          {"precision", r.overall.precision},
          {"recall", r.overall.recall},
          {"chance_hit_at_1", r.overall.chance}}},
        {"per_predicate", per},
        {"queries", q}}},
      {"semantic", sem},
      {"instance",
       {{"adjusted_rand_index", r.instanceAri}, {"views", r.instanceViews}, {"clustering", "k-means, k = visible ground-truth instances"}}},
      {"protocol",
       {{"min_visible", 0.01},
        {"relevancy", relevancy},
        {"threshold", ro.threshold},
        {"temperature", ro.temperature},
        {"negatives", ro.relationNegatives}}}};
  writeFileAtomic((fs::path(run) / "fields_eval.json").string(), out.dump(2) + "\n");
  return 0;
}

}  // namespace splatrel

namespace splatrel {

namespace {
// BASE_heat.png (over the render) and BASE_relevancy.png (16-bit: relevancy x 65535).
void writeRelevancyMaps(const std::string& base, const FieldView& fv, const std::vector<float>& rho, float threshold, int markX,
                        int markY) {
  savePng(base + "_heat.png", heatOverlay(fv, rho, threshold, markX, markY));
  std::vector<uint16_t> raw(rho.size());
  for (size_t p = 0; p < rho.size(); ++p) raw[p] = uint16_t(std::lround(std::clamp(rho[p], 0.0f, 1.0f) * 65535.0f));
  savePng16(base + "_relevancy.png", fv.camera.width, fv.camera.height, 1, raw);
}

std::string slug(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? char(std::tolower(static_cast<unsigned char>(c))) : '_';
  return o.empty() ? "query" : o;
}

glm::vec3 parseTriple(const std::string& flag, const std::string& s) {
  float v[3];
  char c1 = 0, c2 = 0;
  std::istringstream in(s);
  if (!(in >> v[0] >> c1 >> v[1] >> c2 >> v[2]) || c1 != ',' || c2 != ',' || !in.eof() || !std::isfinite(v[0]) || !std::isfinite(v[1]) ||
      !std::isfinite(v[2]))
    throw std::runtime_error("flag " + flag + " expects X,Y,Z (world coordinates); got '" + s + "'");
  return glm::vec3(v[0], v[1], v[2]);
}

std::pair<float, float> parsePair(const std::string& flag, const std::string& s) {
  float a, b;
  char comma = 0;
  std::istringstream in(s);
  if (!(in >> a >> comma >> b) || comma != ',' || !in.eof()) throw std::runtime_error("flag " + flag + " expects X,Y; got '" + s + "'");
  return {a, b};
}
}  // namespace

namespace {
struct QueryOptions {
  std::string output, split = "test", camera, click, clickObject, point, role = "subject", relevancy = "vocabulary";
  std::string textEncoder, device, gaussians;
  int view = 0;
  std::vector<std::string> relations, objects;
  RelevancyOptions ro;
};

const options::Table<QueryOptions>& queryCommandTable() {
  using Q = QueryOptions;
  static const options::Table<Q> table = [] {
    const options::Table<RelevancyOptions> relevancy = {
        options::number("--temperature", "temperature", &RelevancyOptions::temperature, 1e-3, 1e3, "T",
                        "softmax temperature over the cosines"),
        options::custom<RelevancyOptions>(
            "--negatives", "negatives", "A,B,C", "the phrases a relation is held against",
            [](RelevancyOptions& r, const std::string& s) {
              r.relationNegatives.clear();
              for (size_t p = 0; p <= s.size();) {
                size_t q = s.find(',', p);
                if (q == std::string::npos) q = s.size();
                if (q > p) r.relationNegatives.push_back(s.substr(p, q - p));
                p = q + 1;
              }
              if (r.relationNegatives.empty()) throw std::runtime_error("flag --negatives needs at least one phrase");
            },
            [](const RelevancyOptions& r) {
              std::string out;
              for (const auto& n : r.relationNegatives) out += (out.empty() ? "" : ",") + n;
              return out;
            }),
    };
    return options::concat(
        {options::text("-o", "output", &Q::output, "DIR", "the output folder"),
         options::number("--view", "view", &Q::view, 0, 1e9, "I", "the view of --split the query is rendered from"),
         options::choice("--split", "split", &Q::split, {"test", "train"}, "the split --view counts in"),
         options::text("--camera", "camera", &Q::camera, "FILE",
                       "any camera instead of a view: a JSON pose and intrinsics (docs/formats.md)"),
         options::text("--click", "click", &Q::click, "X,Y", "the query point: a pixel, lifted with the rendered depth"),
         options::text("--click-object", "click_object", &Q::clickObject, "NAME|ID",
                       "the query point: the object's most interior pixel (scene datasets)"),
         options::text("--point", "point", &Q::point, "X,Y,Z", "the query point: a world point (the latents of the Gaussians covering it)"),
         options::list("--relation", "relations", &Q::relations, "TEXT", "a relation to map (\"standing on\")"),
         options::list("--object", "objects", &Q::objects, "TEXT", "an object text to map (the semantic head)"),
         options::choice("--role", "role", &Q::role, {"subject", "object"},
                         "subject: what is <click> RELATION?; object: what is RELATION <click>?"),
         cli::relevancyOption(&Q::relevancy),
         options::text("--gaussians", "gaussians", &Q::gaussians, "FILE.ply",
                       "also the per-Gaussian relevancy of each --relation as a PLY"),
         cli::textEncoderOption(&Q::textEncoder), cli::deviceOption(&Q::device)},
        options::lift(relevancy, &Q::ro));
  }();
  return table;
}
// What the flags say together: the texts, one query point, a camera or a view (usage errors).
void checkQueryFlags(const QueryOptions& o, const std::set<std::string>& given) {
  auto has = [&](const char* key) { return given.count(key) > 0; };
  const auto& relations = o.relations;
  const auto& objects = o.objects;
  if (relations.empty() && objects.empty()) throw cli::UsageError("query needs at least one --relation TEXT or --object TEXT");
  for (const auto& r : relations)
    if (r.find_first_not_of(" \t") == std::string::npos) throw cli::UsageError("--relation is empty");
  for (const auto& r : objects)
    if (r.find_first_not_of(" \t") == std::string::npos) throw cli::UsageError("--object is empty");
  std::set<std::string> slugs;
  for (const auto& r : relations)
    if (!slugs.insert(slug(r)).second) throw cli::UsageError("--relation '" + r + "' repeats another (file names " + slug(r) + "_*)");
  for (const auto& r : objects)
    if (!slugs.insert("object_" + slug(r)).second) throw cli::UsageError("--object '" + r + "' repeats another");
  if (int(has("click")) + int(has("click_object")) + int(has("point")) > 1)
    throw cli::UsageError("give one of --click, --click-object and --point");
  if (!relations.empty() && !has("click") && !has("click_object") && !has("point"))
    throw cli::UsageError(
        "--relation needs --click X,Y (a pixel of the view), --click-object NAME|ID (scene datasets: its most interior pixel) or --point "
        "X,Y,Z (a world point)");
  if (has("camera") && has("view")) throw cli::UsageError("give --view I or --camera FILE, not both");
  if (has("camera") && has("click_object"))
    throw cli::UsageError("--click-object needs a dataset view (its instance map): with --camera, click a pixel or give --point");
  if (!o.gaussians.empty() && relations.empty())
    throw cli::UsageError("--gaussians writes the per-Gaussian relevancy of each --relation: give at least one");
}

json instanceList(const std::vector<RankedInstance>& ranked, const std::map<int, std::string>& names) {
  json il = json::array();
  for (const auto& r : ranked) {
    auto it = names.find(r.id);
    il.push_back({{"id", r.id}, {"name", it == names.end() ? "" : it->second}, {"mean_relevancy", r.mean}, {"pixels", r.pixels}});
  }
  return il;
}
// What a scene dataset says of a view: its instance map (a dataset view with one of its size; else empty), the
// objects' names and the ground-truth triples (subject, object, predicate).
struct ViewTruth {
  std::vector<uint16_t> inst;
  std::map<int, std::string> names;
  std::vector<std::tuple<int, int, std::string>> truth;
};
ViewTruth viewTruth(const std::string& dataDir, const View& view, bool datasetView) {
  ViewTruth t;
  if (datasetView && fs::exists(fs::path(dataDir) / "transforms.json")) {
    const auto maps = readSceneMaps(dataDir).frames;
    if (auto it = maps.find(fs::path(view.imagePath).stem().string()); it != maps.end()) {
      int w, h, ch;
      auto m = loadPng16(it->second.instance, &w, &h, &ch);
      if (w == view.camera.width && h == view.camera.height && ch == 1) t.inst = std::move(m);
    }
  }
  for (const auto& o : readSceneObjects(dataDir)) t.names[o.id] = o.name;
  if (hasSceneRelationships(dataDir))
    for (const auto& r : readSceneRelationships(dataDir).triples) t.truth.emplace_back(r.subject, r.object, r.predicate);
  return t;
}

std::string nameOf(const ViewTruth& t, int id) {
  auto it = t.names.find(id);
  return it == t.names.end() ? "" : it->second;
}

// --click-object NAME|ID: the object's most interior pixel in the view.
std::pair<int, int> objectPixel(const ViewTruth& t, const Camera& cam, const std::string& want, const std::string& dataDir) {
  if (t.inst.empty())
    throw std::runtime_error("--click-object needs a scene dataset with instance maps; " + dataDir + " has none for this view");
  int id = 0;
  for (const auto& [i, n] : t.names)
    if (n == want || std::to_string(i) == want) id = i;
  if (id == 0) throw std::runtime_error("--click-object: no object '" + want + "' in " + dataDir + "/objects.json");
  int cx = -1, cy = -1;
  for (const auto& an : markAnchors(t.inst, cam.width, cam.height))
    if (an.mark == id) cx = an.x, cy = an.y;
  if (cx < 0) throw std::runtime_error("--click-object: '" + want + "' is not visible in this view");
  return {cx, cy};
}

// A relation map against the view's instances: their ranking, the clicked one, the ground-truth answers and the
// render | heat | truth picture (BASE_compare.png); prints the question and the top three.
void scoreRelationInstances(json& q, const ViewTruth& t, const FieldView& fv, const std::vector<float>& rho, const std::string& relation,
                            QueryRole role, int clicked, int cx, int cy, float threshold, const std::string& base) {
  const auto ranked = rankInstances(rho, t.inst);
  q["instances"] = instanceList(ranked, t.names);
  q["clicked_instance"] = clicked;
  std::set<int> answers;
  for (const auto& [ts, to, tp] : t.truth)
    if (tp == relation && (role == QueryRole::Subject ? ts == clicked : to == clicked))
      answers.insert(role == QueryRole::Subject ? to : ts);
  q["ground_truth"] = std::vector<int>(answers.begin(), answers.end());
  savePng(base + "_compare.png", answerComparison(fv, heatOverlay(fv, rho, threshold, cx, cy), t.inst, answers, clicked));
  q["compare"] = base + "_compare.png";
  const std::string name = t.names.count(clicked) ? nameOf(t, clicked) : "?";
  if (role == QueryRole::Subject) std::printf("what is <click: %s> %s? ", name.c_str(), relation.c_str());
  else std::printf("what is %s <click: %s>? ", relation.c_str(), name.c_str());
  int shown = 0;
  for (const auto& r : ranked)
    if (r.id != clicked && shown < 3) std::printf("%s%s %.2f", shown++ ? ", " : "", nameOf(t, r.id).c_str(), r.mean);
}

// --gaussians FILE.ply: each relation's relevancy per Gaussian as a property of the run's PLY.
json writeGaussianRelevancy(const std::string& ply, const RunFiles& rf, const FieldDecoders& dec, const QueryPoint& qp, QueryRole role,
                            const std::vector<std::string>& relations, const std::vector<RelationTerms>& terms,
                            const RelevancyOptions& ro) {
  std::vector<PlyProperty> props;
  json gq = json::array();
  for (size_t k = 0; k < relations.size(); ++k) {
    auto t0 = std::chrono::steady_clock::now();
    auto g = gaussianRelationRelevancy(dec, rf.model, qp, role, terms[k], ro.temperature);
    double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    size_t above = size_t(std::count_if(g.begin(), g.end(), [&](float v) { return v > ro.threshold; }));
    std::printf("per-Gaussian \"%s\": %zu of %zu Gaussians above %.1f (%.0f ms)\n", relations[k].c_str(), above, g.size(), ro.threshold,
                ms);
    props.push_back({"relevancy_" + slug(relations[k]), std::move(g)});
    gq.push_back({{"relation", relations[k]}, {"property", props.back().name}, {"above_threshold", above}, {"ms", ms}});
  }
  writeGaussianPly(ply, rf.model, rf.shDegree, props);
  return {{"ply", ply}, {"properties", gq}};
}
// A noun near a class the semantic head was trained on asks for that class; `texts` get the class, `matches`
// what was taken ("couch -> sofa 0.85"; empty where the noun went as it was).
void matchObjectClasses(const RunFiles& rf, TextEncoder& enc, std::vector<std::string>& texts, std::vector<std::string>& matches) {
  if (texts.empty()) return;
  std::vector<std::string> classes;
  try {
    classes = defaultClassVocabulary(rf);
  } catch (const std::runtime_error&) {}
  for (size_t k = 0; k < texts.size(); ++k)
    if (auto m = matchClass(classMatchingEncoder(enc), texts[k], classes)) matches[k] = describeMatch(texts[k], *m), texts[k] = m->name;
}

// --object TEXT: the semantic head's map (object_SLUG_*.png) and the view's instances ranked by it.
json objectQuery(const FieldDecoders& dec, const FieldView& fv, const ViewTruth& vt, const std::string& object, const std::string& match,
                 const std::vector<float>& phrase, const std::vector<std::vector<float>>& negatives, const RelevancyOptions& ro,
                 const std::string& outDir) {
  auto t0 = std::chrono::steady_clock::now();
  auto rho = objectRelevancy(dec, fv, phrase, negatives, ro.temperature);
  double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::string base = (fs::path(outDir) / ("object_" + slug(object))).string();
  writeRelevancyMaps(base, fv, rho, ro.threshold, -100, -100);
  json q{{"object", object}, {"class_match", match}, {"heat_map", base + "_heat.png"}, {"relevancy", base + "_relevancy.png"}, {"ms", ms}};
  std::printf("object \"%s\"", object.c_str());
  if (!match.empty()) std::printf(" (%s)", match.c_str());
  if (!vt.inst.empty()) {
    const auto ranked = rankInstances(rho, vt.inst);
    q["instances"] = instanceList(ranked, vt.names);
    std::printf(":");
    for (size_t i = 0; i < ranked.size() && i < 3; ++i)
      std::printf("%s %s %.2f", i ? "," : "", nameOf(vt, ranked[i].id).c_str(), ranked[i].mean);
  }
  std::printf("  (%.0f ms)\n", ms);
  return q;
}
// --point X,Y,Z: the query at a world point, its pixel in the view for the pictures (-100 where it is behind the
// camera or outside the image) and whether a surface before it hides it there.
QueryPoint queryAtWorldPoint(const GaussianModel& model, const Camera& cam, const FieldView& fv, const glm::vec3& point, float extent,
                             int* cx, int* cy, bool* hidden) {
  const QueryPoint qp = queryAtPoint(model, point);
  const glm::vec4 c = cam.viewmat * glm::vec4(point, 1.0f);
  *cx = *cy = -100;
  if (c.z > 1e-6f) {
    const float px = cam.fx * c.x / c.z + cam.cx, py = cam.fy * c.y / c.z + cam.cy;
    if (px >= 0 && py >= 0 && px < float(cam.width) && py < float(cam.height)) *cx = int(px), *cy = int(py);
  }
  // The point's instance is the one at its pixel only where the view sees the point, not a surface before it.
  *hidden = *cx >= 0 && std::abs(fv.depth[size_t(*cy) * cam.width + *cx] - c.z) > 0.02f * extent;
  return qp;
}
}  // namespace

cli::CommandFlags queryCommandFlags() { return cli::commandFlags(queryCommandTable()); }

namespace {
// The view a query renders: view `index` of the split ("train" or "test").
View viewOfSplit(const Dataset& ds, const std::string& split, long index) {
  const auto& views = split == "test" ? ds.test : ds.train;
  if (index < 0 || size_t(index) >= views.size())
    throw std::runtime_error("--view " + std::to_string(index) + " is out of range: the " + split + " split has " +
                             std::to_string(views.size()) + " views");
  return views[size_t(index)];
}

// One relation's relevancy from the query point: its maps written under outDir, its scores per instance where the
// dataset has instance maps; query.json's entry.
json relationQuery(VulkanContext& ctx, const RunFiles& rf, const FieldDecoders& dec, const FieldView& fv, const ViewTruth& vt,
                   const QueryPoint& qp, QueryRole role, const std::string& relation, const std::vector<float>& phrase,
                   const std::vector<std::vector<float>>& negatives, const RelevancyOptions& ro, const glm::vec3& background, int clicked,
                   int cx, int cy, const std::string& outDir) {
  auto t0 = std::chrono::steady_clock::now();
  const RelationTerms terms = relationTerms(dec, relation, phrase, negatives, ro.mode);
  std::unique_ptr<SplatRasterizer> craster;
  std::unique_ptr<GaussianDeviceArrays> cdev;
  if (dec.conditioned()) {
    craster = std::make_unique<SplatRasterizer>(ctx, uint32_t(dec.projection.cols()));
    cdev = std::make_unique<GaussianDeviceArrays>(ctx, "query.conditioned.");
  }
  auto rho = dec.conditioned() ? conditionedRelationRelevancy(*craster, *cdev, rf.model, rf.shDegree, background, dec, fv, qp, role, terms,
                                                              ro.temperature)
                               : relationRelevancy(dec, fv, qp, role, terms, ro.temperature);
  double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::string base = (fs::path(outDir) / slug(relation)).string();
  writeRelevancyMaps(base, fv, rho, ro.threshold, cx, cy);
  json q{{"relation", relation},
         {"heat_map", base + "_heat.png"},
         {"relevancy", base + "_relevancy.png"},
         {"ms", ms},
         {"relevancy_rule", terms.vocabulary ? "vocabulary" : "canonical"},
         {"trained_sets", terms.matched}};
  if (!vt.inst.empty()) {
    scoreRelationInstances(q, vt, fv, rho, relation, role, clicked, cx, cy, ro.threshold, base);
    std::printf("  (%.0f ms)\n", ms);
  } else {
    std::printf("%s: map written (%.0f ms)\n", relation.c_str(), ms);
  }
  return q;
}
}  // namespace

int cmdQuery(int argc, char** argv) {
  QueryOptions o;
  std::set<std::string> given;
  cli::Args a = cli::parseCommandLine(argc, argv, queryCommandTable(), o, &given);
  if (a.positional().size() != 1 || o.output.empty()) throw cli::UsageError("query takes one RUN and -o DIR");
  const std::string run = a.positional()[0], outDir = o.output;
  auto has = [&](const char* key) { return given.count(key) > 0; };
  // Everything is checked before anything is written.
  checkQueryFlags(o, given);
  const auto& relations = o.relations;
  const auto& objects = o.objects;
  const std::string roleName = o.role;
  const QueryRole role = roleName == "subject" ? QueryRole::Subject : QueryRole::Object;
  const bool hasPoint = has("point");
  glm::vec3 point(0.0f);
  std::pair<float, float> click{-1.0f, -1.0f};
  try {
    if (hasPoint) point = parseTriple("--point", o.point);
    if (has("click")) click = parsePair("--click", o.click);
  } catch (const std::runtime_error& e) {
    throw cli::UsageError(e.what());
  }
  const Camera fileCamera = has("camera") ? loadCameraJson(o.camera) : Camera{};
  auto [cxf, cyf] = click;
  RelevancyOptions ro = o.ro;
  ro.mode = relevancyModeOf(o.relevancy);
  const std::string gaussiansPly = o.gaussians;
  if (!gaussiansPly.empty()) {
    fs::path parent = fs::path(gaussiansPly).parent_path();
    if (!parent.empty() && !fs::is_directory(parent))
      throw std::runtime_error("--gaussians " + gaussiansPly + ": folder " + parent.string() + " does not exist");
  }
  RunFiles rf = loadRun(run);
  FieldDecoders dec = loadRunFields(rf, run);
  auto enc = queryTextEncoder(dec, o.textEncoder, textEncoderKeyFromEnvironment());
  if (!objects.empty() && !dec.hasSemantic())
    throw std::runtime_error(
        run + "/fields.bin has no semantic head (its store held no class names: rebuild the store with splatrel supervise and fit again)");
  DatasetOptions dopt = rf.dataset;
  Dataset ds = loadDataset(rf.dataDir, dopt);
  const std::string split = o.split;
  View view;
  if (has("camera")) view.camera = fileCamera, view.imagePath = o.camera;
  else view = viewOfSplit(ds, split, o.view);
  VulkanContext ctx(contextOptions(o.device));
  SplatRasterizer raster(ctx, rf.model.featureChannels);
  GaussianDeviceArrays dev(ctx, "query.");
  FieldView fv = renderFieldView(raster, dev, rf.model, view.camera, rf.shDegree, dopt.background);
  // Instance maps of scene datasets give per-instance scores (and --click-object its pixel).
  const ViewTruth vt = viewTruth(rf.dataDir, view, !has("camera"));
  int cx = int(cxf), cy = int(cyf);
  if (has("click_object")) std::tie(cx, cy) = objectPixel(vt, view.camera, o.clickObject, rf.dataDir);
  QueryPoint qp;
  bool pointHidden = false;
  if (!relations.empty() && hasPoint) qp = queryAtWorldPoint(rf.model, view.camera, fv, point, ds.extent, &cx, &cy, &pointHidden);
  else if (!relations.empty()) qp = queryAtPixel(fv, cx, cy);
  auto phrases = enc->encode(relations);
  // A noun near a class the semantic head was trained on asks for that class ("couch -> sofa 0.85"); others go as
  // they are (open vocabulary).
  std::vector<std::string> objectTexts = objects, objectMatches(objects.size());
  matchObjectClasses(rf, *enc, objectTexts, objectMatches);
  auto objectPhrases = enc->encode(objectTexts);
  auto objectNegatives = enc->encode(ro.objectNegatives);
  auto negatives = enc->encode(ro.relationNegatives);
  fs::create_directories(outDir);
  savePng((fs::path(outDir) / "render.png").string(), Image{view.camera.width, view.camera.height, 3, fv.rgb});
  json summary{{"run", run},
               {"view", view.imagePath},
               {"split", has("camera") ? "camera" : split},
               {"camera", cameraJson(view.camera)},
               {"click", {cx, cy}},
               {"query_point", {qp.position.x, qp.position.y, qp.position.z}},
               {"role", roleName},
               {"temperature", ro.temperature},
               {"threshold", ro.threshold},
               {"negatives", ro.relationNegatives},
               {"queries", json::array()}};
  for (size_t k = 0; k < relations.size(); ++k) {
    const int clicked = !vt.inst.empty() && cx >= 0 && cy >= 0 && !pointHidden ? vt.inst[size_t(cy) * view.camera.width + cx] : 0;
    summary["queries"].push_back(
        relationQuery(ctx, rf, dec, fv, vt, qp, role, relations[k], phrases[k], negatives, ro, dopt.background, clicked, cx, cy, outDir));
  }
  if (!gaussiansPly.empty()) {
    std::vector<RelationTerms> terms;
    for (size_t k = 0; k < relations.size(); ++k) terms.push_back(relationTerms(dec, relations[k], phrases[k], negatives, ro.mode));
    summary["gaussians"] = writeGaussianRelevancy(gaussiansPly, rf, dec, qp, role, relations, terms, ro);
  }
  for (size_t k = 0; k < objects.size(); ++k)
    summary["queries"].push_back(objectQuery(dec, fv, vt, objects[k], objectMatches[k], objectPhrases[k], objectNegatives, ro, outDir));
  writeFileAtomic((fs::path(outDir) / "query.json").string(), summary.dump(2) + "\n");
  std::printf(
      "wrote %s (render.png, per relation *_heat.png, *_relevancy.png (16-bit: relevancy x 65535), *_compare.png where the dataset has "
      "instance maps, query.json)\n",
      outDir.c_str());
  return 0;
}

}  // namespace splatrel
