#include "tools/viewer_session.h"

// Our own static copy of stb_image_write (the shared tinygltf may export another).
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "engine/io/base64.h"
#include "fields/graph/segmentation.h"
#include "fields/scene/scene_truth.h"
#include "fields/supervision/class_match.h"
#include "fields/supervision/set_of_mark.h"
#include "tools/relevancy_pictures.h"
#include "tools/environment.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

json cameraOf(const Camera& c) { return cameraJson(c); }

// Pictures are PNG unless the request asks for "format": "jpeg" (smaller and faster to encode and decode; the page
// asks for it).
bool jpegAsked(const json& r) { return r.contains("format") && r["format"] == "jpeg"; }

// A request's string field, checked.
std::string textField(const json& r, const char* key, bool required, size_t maxLen = 200) {
  if (!r.contains(key)) {
    if (required) throw BadRequest(400, std::string("missing '") + key + "'");
    return "";
  }
  if (!r[key].is_string()) throw BadRequest(400, std::string("'") + key + "' must be a string");
  const std::string s = r[key].get<std::string>();
  if (s.size() > maxLen) throw BadRequest(400, std::string("'") + key + "' is longer than " + std::to_string(maxLen) + " characters");
  if (required && s.find_first_not_of(" \t") == std::string::npos) throw BadRequest(400, std::string("'") + key + "' is empty");
  return s;
}

}  // namespace

long requestInteger(const json& r, const char* key, long lo, long hi) {
  if (!r.contains(key)) throw BadRequest(400, std::string("missing '") + key + "'");
  const json& v = r[key];
  const std::string range = std::to_string(lo) + ".." + std::to_string(hi);
  if (!v.is_number_integer()) throw BadRequest(400, std::string("'") + key + "' must be an integer in " + range);
  const bool inRange = v.is_number_unsigned() ? v.get<uint64_t>() <= uint64_t(std::max(hi, 0L)) && uint64_t(lo) <= v.get<uint64_t>()
                                              : v.get<int64_t>() >= lo && v.get<int64_t>() <= hi;
  if (!inRange) throw BadRequest(400, std::string("'") + key + "' must be an integer in " + range);
  return long(v.get<int64_t>());
}

EncodedImage encodeImage(const Image& img, bool jpeg) {
  std::vector<unsigned char> px(size_t(img.width) * img.height * 3);
  for (size_t p = 0; p < size_t(img.width) * img.height; ++p)
    for (int k = 0; k < 3; ++k) {
      const float v = img.channels == 1 ? img.pixels[p] : img.pixels[p * size_t(img.channels) + size_t(k)];
      px[p * 3 + size_t(k)] = (unsigned char)std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f);
    }
  EncodedImage out;
  out.mime = jpeg ? "image/jpeg" : "image/png";
  auto sink = [](void* ctx, void* data, int size) { static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size_t(size)); };
  const int ok = jpeg ? stbi_write_jpg_to_func(sink, &out.bytes, img.width, img.height, 3, px.data(), 90)
                      : stbi_write_png_to_func(sink, &out.bytes, img.width, img.height, 3, px.data(), img.width * 3);
  if (!ok) throw std::runtime_error("could not encode a " + std::to_string(img.width) + "x" + std::to_string(img.height) + " image");
  return out;
}

ViewerSession::ViewerSession(const GraphCommandOptions& options, const std::string& run) : run_(run) {
  const auto t0 = std::chrono::steady_clock::now();
  rf_ = loadRun(run);
  if (fs::exists(fs::path(run) / "fields.bin")) {
    setup_ = std::make_unique<GraphSetup>(graphSetup(options, run));
    classes_ = embedVocabulary(*setup_->enc, setup_->classNames);
    predicates_ = embedVocabulary(*setup_->enc, setup_->predicateNames);
  }
  const Dataset ds = loadDataset(rf_.dataDir, rf_.dataset);
  for (const char* split : {"train", "test"}) {
    const auto& vs = std::string(split) == "train" ? ds.train : ds.test;
    for (size_t i = 0; i < vs.size(); ++i) {
      SessionView v{split, int(i), vs[i]};
      v.view.rgb = Image{};  // the images are not needed, only the cameras
      views_.push_back(std::move(v));
    }
  }
  for (const auto& o : readSceneObjects(rf_.dataDir)) objects_.emplace_back(o.id, o.name);
  if (fs::exists(fs::path(rf_.dataDir) / "transforms.json"))
    for (const auto& [stem, f] : readSceneMaps(rf_.dataDir).frames) instanceMaps_[stem] = f.instance;
  ctx_ = std::make_unique<VulkanContext>(contextOptions(setup_ ? setup_->device : std::string()));
  raster_ = std::make_unique<SplatRasterizer>(*ctx_, rf_.model.featureChannels);
  dev_ = std::make_unique<GaussianDeviceArrays>(*ctx_, "serve.");
  if (setup_) {
    if (setup_->latents == "lifted")
      lifted_ = liftedLatents(*ctx_, rf_.model, rf_.shDegree, rf_.dataset.background, liftingViews(ds.train));
    graph_ = buildSceneGraph(setup_->dec, rf_.model, *setup_->enc, classes_, predicates_, setup_->go, lifted_.empty() ? nullptr : &lifted_);
    if (!graph_.instances.empty()) keepGraphEdges(*setup_, graph_);
    if (lifted_.empty()) lifted_ = rf_.model.group(ParamGroup::Features);
  }
  startSeconds_ = msSince(t0) / 1000.0;
}

void ViewerSession::requireField() const {
  if (!setup_) throw BadRequest(409, run_ + " has no relationship field (fit with --fields): the viewer can only render it");
}

json ViewerSession::info() {
  std::lock_guard<std::mutex> lock(mu_);
  json views = json::array();
  for (const auto& v : views_)
    views.push_back({{"split", v.split},
                     {"view", v.index},
                     {"name", fs::path(v.view.imagePath).filename().string()},
                     {"camera", cameraOf(v.view.camera)}});
  json objects = json::array();
  for (const auto& [id, name] : objects_) objects.push_back({{"id", id}, {"name", name}});
  glm::vec3 lo(1e30f), hi(-1e30f);
  const auto& pos = rf_.model.group(ParamGroup::Means);
  for (size_t i = 0; i < rf_.model.count; ++i) {
    const glm::vec3 p(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
    lo = glm::min(lo, p), hi = glm::max(hi, p);
  }
  json j{{"run", run_},           {"dataset", rf_.dataDir},       {"gaussians", rf_.model.count},
         {"views", views},        {"objects", objects},           {"bounds", {{"min", {lo.x, lo.y, lo.z}}, {"max", {hi.x, hi.y, hi.z}}}},
         {"field", bool(setup_)}, {"load_seconds", startSeconds_}};
  if (setup_) {
    j["predicates"] = setup_->predicateNames;
    j["classes"] = setup_->classNames;
    j["instances"] = graph_.instances.size();
  }
  return j;
}

const ViewerSession::SessionView& ViewerSession::datasetView(const json& r) const {
  const std::string split = r.contains("split") ? textField(r, "split", true, 8) : "train";
  if (split != "train" && split != "test") throw BadRequest(400, "'split' must be train or test");
  const long i = requestInteger(r, "view", 0, 1 << 20);
  for (const auto& v : views_)
    if (v.split == split && v.index == i) return v;
  throw BadRequest(404, "no " + split + " view " + std::to_string(i));
}

Camera ViewerSession::requestCamera(const json& r) {
  if (!r.is_object()) throw BadRequest(400, "the request body must be a JSON object");
  Camera cam;
  if (r.contains("camera")) {
    try {
      cam = cameraFromJson(r["camera"], "request 'camera'");
    } catch (const std::runtime_error& e) {
      throw BadRequest(400, e.what());
    }
  } else if (r.contains("view")) {
    std::lock_guard<std::mutex> lock(mu_);
    cam = datasetView(r).view.camera;
    if (r.contains("width")) {  // the view's camera at another width (the same field of view and aspect)
      const long w = requestInteger(r, "width", 16, 1024);
      const float f = float(w) / float(cam.width);
      cam.width = int(w);
      cam.height = std::max(1, int(std::lround(cam.height * f)));
      cam.fx *= f, cam.fy *= f, cam.cx *= f, cam.cy *= f;
    }
  } else {
    throw BadRequest(400, "give 'view' (a dataset view) or 'camera' (a query camera: docs/formats.md)");
  }
  if (cam.width > 1024 || cam.height > 1024) throw BadRequest(400, "the camera is larger than 1024 x 1024 pixels");
  bool finite =
      std::isfinite(cam.fx) && std::isfinite(cam.fy) && std::isfinite(cam.cx) && std::isfinite(cam.cy) && cam.fx > 0 && cam.fy > 0;
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 4; ++k) finite = finite && std::isfinite(cam.viewmat[c][k]) && std::abs(cam.viewmat[c][k]) < 1e6f;
  if (!finite) throw BadRequest(400, "the camera has a non-finite, huge or non-positive value (focal lengths > 0, |entries| < 1e6)");
  return cam;
}

const FieldView& ViewerSession::fieldView(const Camera& cam) {
  const std::string key = cameraOf(cam).dump();
  if (!cached_ || key != cachedKey_) {
    cached_ = std::make_unique<FieldView>(renderFieldView(*raster_, *dev_, rf_.model, cam, rf_.shDegree, rf_.dataset.background));
    cachedKey_ = key;
  }
  return *cached_;
}

EncodedImage ViewerSession::render(const Camera& cam, bool jpeg) {
  std::lock_guard<std::mutex> lock(mu_);
  const FieldView& fv = fieldView(cam);
  return encodeImage(Image{cam.width, cam.height, 3, fv.rgb}, jpeg);
}

json ViewerSession::query(const Camera& cam, const json& r) {
  std::lock_guard<std::mutex> lock(mu_);
  requireField();
  const auto t0 = std::chrono::steady_clock::now();
  const FieldDecoders& dec = setup_->dec;
  RelevancyOptions ro;
  ro.mode = setup_->go.relevancy.mode;
  const std::string relation = textField(r, "relation", false), object = textField(r, "object", false);
  if (relation.empty() == object.empty()) throw BadRequest(400, "give 'relation' (with 'click') or 'object', one of them");
  const FieldView& fv = fieldView(cam);
  const double renderMs = msSince(t0);
  std::vector<float> rho;
  json out{{"render_ms", renderMs}};
  int cx = -100, cy = -100;
  if (!relation.empty()) {
    if (!r.contains("click") || !r["click"].is_array() || r["click"].size() != 2 || !r["click"][0].is_number() ||
        !r["click"][1].is_number())
      throw BadRequest(400, "'click' must be [x, y] (pixels of the camera's image)");
    const double px = r["click"][0].get<double>(), py = r["click"][1].get<double>();
    // Checked before the conversion to int (1e308 would be undefined behaviour there).
    if (!std::isfinite(px) || !std::isfinite(py) || std::fabs(px) > 1e6 || std::fabs(py) > 1e6)
      throw BadRequest(400, "'click' must be [x, y] inside the camera's image");
    cx = int(std::floor(px)), cy = int(std::floor(py));
    const std::string roleName = r.contains("role") ? textField(r, "role", true, 8) : "subject";
    if (roleName != "subject" && roleName != "object") throw BadRequest(400, "'role' must be subject or object");
    const QueryRole role = roleName == "subject" ? QueryRole::Subject : QueryRole::Object;
    QueryPoint qp;
    try {
      qp = queryAtPixel(fv, cx, cy);
    } catch (const std::runtime_error& e) {
      throw BadRequest(400, e.what());
    }
    auto phrase = setup_->enc->encode({relation});
    const auto negatives = setup_->enc->encode(ro.relationNegatives);
    const RelationTerms terms = relationTerms(dec, relation, phrase[0], negatives, ro.mode);
    if (dec.conditioned()) {
      SplatRasterizer craster(*ctx_, uint32_t(dec.projection.cols()));
      GaussianDeviceArrays cdev(*ctx_, "serve.conditioned.");
      rho = conditionedRelationRelevancy(craster, cdev, rf_.model, rf_.shDegree, rf_.dataset.background, dec, fv, qp, role, terms,
                                         ro.temperature);
    } else {
      rho = relationRelevancy(dec, fv, qp, role, terms, ro.temperature);
    }
    // The graph's instances ranked by the mean relevancy of their Gaussians (any camera, not only dataset views).
    const std::vector<float> g = gaussianRelationRelevancy(dec, rf_.model, qp, role, terms, ro.temperature);
    std::vector<std::pair<double, int>> ranked;
    for (const auto& in : graph_.instances) {
      double s = 0;
      for (uint32_t k : in.gaussians) s += g[k];
      ranked.emplace_back(in.gaussians.empty() ? 0.0 : s / double(in.gaussians.size()), in.id);
    }
    std::sort(ranked.begin(), ranked.end(),
              [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    // The clicked instance: the graph instance of the Gaussian nearest the query point.
    int clicked = 0;
    float best = 1e30f;
    const auto& pos = rf_.model.group(ParamGroup::Means);
    for (size_t i = 0; i < rf_.model.count; ++i) {
      const float d = glm::length(glm::vec3(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]) - qp.position);
      if (d < best && graph_.gaussianInstance[i]) best = d, clicked = graph_.gaussianInstance[i];
    }
    json top = json::array();
    for (const auto& [s, id] : ranked) {
      if (id == clicked) continue;
      top.push_back({{"instance", id}, {"label", graph_.instances[size_t(id) - 1].label()}, {"relevancy", s}});
      if (top.size() == 5) break;
    }
    out["relation"] = relation;
    out["role"] = roleName;
    out["click"] = {cx, cy};
    out["clicked_instance"] = clicked;
    out["clicked_label"] = clicked ? graph_.instances[size_t(clicked) - 1].label() : "";
    out["query_point"] = {qp.position.x, qp.position.y, qp.position.z};
    out["top"] = top;
    out["relevancy_rule"] = terms.vocabulary ? "vocabulary" : "canonical";
  } else {
    if (!dec.hasSemantic()) throw BadRequest(409, run_ + "/fields.bin has no semantic head: object queries need one");
    // The semantic head knows the class names: a noun near one asks for it ("couch -> sofa 0.85").
    const auto m = matchClass(classMatchingEncoder(*setup_->enc), object, setup_->classNames);
    auto phrase = setup_->enc->encode({m ? m->name : object});
    rho = objectRelevancy(dec, fv, phrase[0], setup_->enc->encode(ro.objectNegatives), ro.temperature);
    out["object"] = object;
    out["object_class"] = m ? m->name : "";
    out["object_match"] = m ? describeMatch(object, *m) : "";
  }
  size_t hot = 0;
  for (float v : rho) hot += v > ro.threshold;
  const auto te = std::chrono::steady_clock::now();
  const EncodedImage pic = encodeImage(heatOverlay(fv, rho, ro.threshold, cx, cy), jpegAsked(r));
  out["hot_pixels"] = hot;
  out["threshold"] = ro.threshold;
  out["image"] = "data:" + pic.mime + ";base64," + base64Encode(pic.bytes);
  out["encode_ms"] = msSince(te);
  out["ms"] = msSince(t0);
  return out;
}

json ViewerSession::graph() {
  std::lock_guard<std::mutex> lock(mu_);
  requireField();
  json nodes = json::array();
  for (const auto& in : graph_.instances) {
    json tags = json::array();
    for (const auto& [c, p] : in.tags) tags.push_back({{"class", c}, {"p", p}});
    nodes.push_back({{"id", in.id},
                     {"label", in.label()},
                     {"tags", tags},
                     {"gaussians", in.gaussians.size()},
                     {"centroid", {in.centroid.x, in.centroid.y, in.centroid.z}},
                     {"box_min", {in.boxMin.x, in.boxMin.y, in.boxMin.z}},
                     {"box_max", {in.boxMax.x, in.boxMax.y, in.boxMax.z}}});
  }
  json edges = json::array();
  for (const auto& pr : graph_.pairs)
    for (const auto& [p, s] : graph_.edgesOf(pr))
      edges.push_back({{"subject", pr.subject}, {"object", pr.object}, {"predicate", p}, {"score", s}});
  return json{{"nodes", nodes}, {"edges", edges}, {"threshold", setup_->go.edgeThreshold}, {"rule", setup_->edgeRuleUsed}};
}

Image ViewerSession::tinted(const Camera& cam, const std::vector<int>& instances, const std::vector<int>& others) {
  const size_t N = rf_.model.count;
  std::vector<float> mask(N, 0.0f), other(N, 0.0f);
  const std::set<int> in(instances.begin(), instances.end()), ot(others.begin(), others.end());
  for (size_t i = 0; i < N; ++i) {
    mask[i] = in.count(graph_.gaussianInstance[i]) ? 1.0f : 0.0f;
    other[i] = ot.count(graph_.gaussianInstance[i]) ? 1.0f : 0.0f;
  }
  std::vector<float> rgb;
  const std::vector<float> m = renderChannel(*ctx_, rf_.model, rf_.shDegree, rf_.dataset.background, cam, mask, &rgb);
  const std::vector<float> o = others.empty() ? std::vector<float>(m.size(), 0.0f)
                                              : renderChannel(*ctx_, rf_.model, rf_.shDegree, rf_.dataset.background, cam, other, nullptr);
  return tintedAnswer(Image{cam.width, cam.height, 3, rgb}, m, o);
}

json ViewerSession::highlight(const Camera& cam, int instance, bool jpeg) {
  std::lock_guard<std::mutex> lock(mu_);
  requireField();
  if (instance < 1 || size_t(instance) > graph_.instances.size())
    throw BadRequest(404, "no instance " + std::to_string(instance) + " (the graph has " + std::to_string(graph_.instances.size()) + ")");
  const EncodedImage pic = encodeImage(tinted(cam, {instance}, {}), jpeg);
  return json{{"instance", instance},
              {"label", graph_.instances[size_t(instance) - 1].label()},
              {"image", "data:" + pic.mime + ";base64," + base64Encode(pic.bytes)}};
}

json ViewerSession::segment(const Camera& cam, const std::string& text, bool jpeg) {
  std::lock_guard<std::mutex> lock(mu_);
  requireField();
  const auto t0 = std::chrono::steady_clock::now();
  SegmentResult r;
  try {
    if (!relations_) relations_ = fieldInstanceRelations(graph_, setup_->dec, rf_.model, lifted_, *setup_->enc, predicates_, setup_->go);
    r = segmentInstances(graph_, setup_->dec, rf_.model, lifted_, *setup_->enc, classes_, predicates_, text, setup_->go, relations_.get());
  } catch (const std::runtime_error& e) {
    throw BadRequest(400, e.what());
  }
  const EncodedImage pic = encodeImage(tinted(cam, r.kept, r.partnerInstances), jpeg);
  json kept = json::array();
  for (int id : r.kept) kept.push_back({{"instance", id}, {"label", graph_.instances[size_t(id) - 1].label()}});
  return json{{"text", text},
              {"subject", r.query.subject},
              {"relation", r.query.predicateText},
              {"object", r.query.object},
              {"subject_class", r.subjectClass},
              {"object_class", r.objectClass},
              {"subject_match", r.subjectMatch},
              {"object_match", r.objectMatch},
              {"kept", kept},
              {"below_threshold", r.belowThreshold},
              {"object_instances", r.objectInstances},
              {"partner_instances", r.partnerInstances},
              {"answer_role", r.query.answer == QueryRole::Subject ? "subject" : "object"},
              {"image", "data:" + pic.mime + ";base64," + base64Encode(pic.bytes)},
              {"ms", msSince(t0)}};
}

std::vector<uint16_t> ViewerSession::instanceMap(const SessionView& v) const {
  auto it = instanceMaps_.find(fs::path(v.view.imagePath).stem().string());
  if (it == instanceMaps_.end()) return {};
  int w, h, ch;
  auto m = loadPng16(it->second, &w, &h, &ch);
  if (w == v.view.camera.width && h == v.view.camera.height && ch == 1) return m;
  return {};
}

json ViewerSession::anchor(const json& r) {
  std::lock_guard<std::mutex> lock(mu_);
  const SessionView& v = datasetView(r);
  const std::string want = textField(r, "object", true);
  int id = 0;
  for (const auto& [i, n] : objects_)
    if (n == want || std::to_string(i) == want) id = i;
  if (!id) throw BadRequest(404, "no object '" + want + "' in " + rf_.dataDir + "/objects.json");
  const std::vector<uint16_t> inst = instanceMap(v);
  if (inst.empty()) throw BadRequest(409, rf_.dataDir + " has no instance map for this view (scene datasets have them)");
  for (const auto& an : markAnchors(inst, v.view.camera.width, v.view.camera.height))
    if (an.mark == id) {
      size_t pixels = 0;
      for (uint16_t m : inst) pixels += m == id;
      return json{
          {"object", id},    {"name", want}, {"x", an.x}, {"y", an.y}, {"width", v.view.camera.width}, {"height", v.view.camera.height},
          {"pixels", pixels}};
    }
  throw BadRequest(404, "'" + want + "' is not visible in " + v.split + " view " + std::to_string(v.index));
}

}  // namespace splatrel
