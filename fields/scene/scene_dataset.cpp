#include "fields/scene/scene_dataset.h"
#include "fields/scene/scene_graph_drawing.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "engine/io/image_io.h"
#include "engine/scene/mesh_renderer.h"
#include "fields/scene/scene_relations.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
// Depth PNGs store millimetres (nerfstudio's depth_unit_scale_factor = 0.001).
constexpr double kDepthUnit = 0.001;

Camera lookAt(const glm::vec3& eye, const glm::vec3& target, const glm::vec3& up, int w, int h, float fovDeg) {
  Camera c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = float(0.5 * w / std::tan(0.5 * fovDeg * M_PI / 180.0));
  c.cx = 0.5f * w;
  c.cy = 0.5f * h;
  c.viewmat = lookAtView(eye, target, up);  // OpenCV: y = -up, x = y cross z = z cross up
  return c;
}

json matrixJson(const glm::mat4& m) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m[0][r], m[1][r], m[2][r], m[3][r]});
  return rows;
}
}  // namespace

std::vector<SurfacePoint> sampleSurface(const SceneMesh& s, size_t count, uint32_t seed) {
  std::vector<double> cdf;
  double total = 0;
  for (const auto& t : s.triangles) {
    glm::dvec3 a(s.positions[t.x]), b(s.positions[t.y]), c(s.positions[t.z]);
    total += 0.5 * glm::length(glm::cross(b - a, c - a));
    cdf.push_back(total);
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<SurfacePoint> pts;
  for (size_t i = 0; i < count && total > 0; ++i) {
    size_t t = size_t(std::lower_bound(cdf.begin(), cdf.end(), u(rng) * total) - cdf.begin());
    t = std::min(t, s.triangles.size() - 1);
    double r1 = std::sqrt(u(rng)), r2 = u(rng);
    double wa = 1 - r1, wb = r1 * (1 - r2), wc = r1 * r2;
    const auto& tri = s.triangles[t];
    SurfacePoint p;
    p.position = glm::vec3(wa * glm::dvec3(s.positions[tri.x]) + wb * glm::dvec3(s.positions[tri.y]) + wc * glm::dvec3(s.positions[tri.z]));
    glm::vec2 uv = float(wa) * s.uvs[tri.x] + float(wb) * s.uvs[tri.y] + float(wc) * s.uvs[tri.z];
    const SceneMaterial& m = s.materials[s.triangleMaterial[t]];
    glm::vec4 c = m.baseColor;
    if (m.texture >= 0) {
      const SceneTexture& tx = s.textures[m.texture];
      int x = ((int(std::floor(uv.x * tx.width)) % tx.width) + tx.width) % tx.width;
      int y = ((int(std::floor(uv.y * tx.height)) % tx.height) + tx.height) % tx.height;
      uint32_t v = tx.rgba8[size_t(y) * tx.width + x];
      const glm::vec4 t = glm::vec4(v & 255, (v >> 8) & 255, (v >> 16) & 255, v >> 24) / 255.0f;
      c *= glm::vec4(srgbToLinear(t.r), srgbToLinear(t.g), srgbToLinear(t.b), t.a);
    }
    if (s.colors.size() == s.positions.size())
      c *= glm::vec4(float(wa) * s.colors[tri.x] + float(wb) * s.colors[tri.y] + float(wc) * s.colors[tri.z], 1.0f);
    p.color = glm::vec3(linearToSrgb(c.r), linearToSrgb(c.g), linearToSrgb(c.b));  // the albedo as the images encode it
    glm::vec3 n = float(wa) * s.normals[tri.x] + float(wb) * s.normals[tri.y] + float(wc) * s.normals[tri.z];
    float len = glm::length(n);
    p.normal = len > 0 ? n / len : glm::vec3(0, 0, 1);
    p.object = s.triangleObject[t];
    pts.push_back(p);
  }
  return pts;
}

void writePointCloudPly(const std::string& path, const std::vector<SurfacePoint>& pts) {
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment splatrel scene surface samples\nelement vertex " +
                    std::to_string(pts.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
                    "property uchar blue\nproperty ushort instance\nend_header\n";
  for (const auto& p : pts) {
    out.append(reinterpret_cast<const char*>(&p.position), 12);
    for (int k = 0; k < 3; ++k) out.push_back(char(uint8_t(std::lround(p.color[k] * 255.0f))));
    uint16_t id = uint16_t(p.object);
    out.append(reinterpret_cast<const char*>(&id), 2);
  }
  writeFileAtomic(path, out);
}

GraphExport sceneGraphExport(const SceneMesh& s, const std::vector<Relation>& rel, const std::string& scan) {
  GraphExport g;
  g.scan = scan;
  g.predicates = geometricPredicates();
  for (const auto& o : s.objects)
    g.objects.push_back({o.id, o.className, {{o.className, 1.0f}}, 1.0f, o.bboxMin, o.bboxMax, 0.5f * (o.bboxMin + o.bboxMax), 0});
  for (const auto& r : rel)
    g.relations.push_back({r.subject, r.object, r.predicate, 1.0f, "ground truth: the scene's geometry (docs/formats.md)"});
  return g;
}

bool enclosesCenter(MeshRenderer& r, const SceneMesh& s) {
  if (s.triangles.empty()) return false;
  const glm::vec3 center = 0.5f * (s.boundsMin + s.boundsMax);
  const glm::vec3 dirs[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  size_t hit = 0, all = 0;
  for (const glm::vec3& d : dirs) {
    const glm::vec3 up = std::abs(d.y) > 0.5f ? glm::vec3(0, 0, 1) : glm::vec3(0, 1, 0);
    const MeshView v = r.render(lookAt(center, center + d, up, 16, 16, 90.0f));
    for (uint32_t id : v.objects) hit += id != 0, ++all;
  }
  return double(hit) >= 0.95 * double(all);
}

std::vector<int> objectsOfInterest(const SceneMesh& s) {
  const glm::vec3 ext = glm::max(s.boundsMax - s.boundsMin, glm::vec3(1e-6f));
  std::vector<int> out, all;
  for (const SceneObject& ob : s.objects) {
    if (!(ob.bboxMin.x <= ob.bboxMax.x)) continue;  // no geometry
    all.push_back(ob.id);
    const glm::vec3 e = (ob.bboxMax - ob.bboxMin) / ext;
    const int wide = int(e.x >= 0.5f) + int(e.y >= 0.5f) + int(e.z >= 0.5f);
    if (wide < 2) out.push_back(ob.id);
  }
  return out.empty() ? all : out;
}

namespace {
std::vector<Camera> interiorRig(MeshRenderer& r, const SceneMesh& s, const SceneDatasetOptions& o) {
  if (glm::length(glm::normalize(o.up) - glm::vec3(0, 1, 0)) > 1e-4f) throw std::runtime_error("the interior rig expects +y up (glTF's)");
  const std::vector<int> targets = objectsOfInterest(s);
  if (targets.empty()) throw std::runtime_error("the interior rig: the scene has no objects");
  std::vector<uint8_t> interest(s.objects.size() + 1, 0);
  for (int id : targets) interest[size_t(id)] = 1;
  const glm::vec3 lo = s.boundsMin, hi = s.boundsMax, ext = hi - lo, center = 0.5f * (lo + hi);
  const float floorY = lo.y, room = ext.y;
  const float heights[2] = {floorY + std::min(o.eyeHeight, 0.8f * room), floorY + std::min(o.tableHeight, 0.8f * room)};
  const glm::vec2 freeLo(lo.x + 0.1f * ext.x, lo.z + 0.1f * ext.z), freeHi(hi.x - 0.1f * ext.x, hi.z - 0.1f * ext.z);
  const int probe = 48;
  std::vector<Camera> cams;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  // Each view aims at the object of interest the views so far show least (a mask's worth of pixels counts as seen;
  // ties in file order), so small objects get as many views as large ones; one that no position shows is given up.
  std::vector<int> seen(s.objects.size() + 1, 0), failed(s.objects.size() + 1, 0), aimed(s.objects.size() + 1, 0);
  for (int attempt = 0; attempt < 4 * o.views && int(cams.size()) < o.views; ++attempt) {
    const int i = int(cams.size());
    int pick = -1;
    for (int id : targets)
      if (failed[size_t(id)] < 3 && (pick < 0 || seen[size_t(id)] < seen[size_t(pick)] ||
                                     (seen[size_t(id)] == seen[size_t(pick)] && aimed[size_t(id)] < aimed[size_t(pick)])))
        pick = id;
    if (pick < 0) break;
    const SceneObject& target = s.objects[size_t(pick) - 1];
    const glm::vec3 aim = 0.5f * (target.bboxMin + target.bboxMax);
    const float h = heights[aimed[size_t(pick)]++ % 2];
    float best = 0;
    glm::vec3 bestEye(0);
    for (int k = 0; k < 12; ++k) {
      const glm::vec3 eye(freeLo.x + u(rng) * (freeHi.x - freeLo.x), h, freeLo.y + u(rng) * (freeHi.y - freeLo.y));
      bool inside = false;
      for (int id : targets) {
        const SceneObject& ob = s.objects[size_t(id) - 1];
        if (glm::all(glm::greaterThanEqual(center, ob.bboxMin)) && glm::all(glm::lessThanEqual(center, ob.bboxMax)))
          continue;  // encloses the room
        inside =
            inside || (glm::all(glm::greaterThanEqual(eye, ob.bboxMin - 0.05f)) && glm::all(glm::lessThanEqual(eye, ob.bboxMax + 0.05f)));
      }
      if (inside || glm::length(aim - eye) < 1e-3f) continue;
      const MeshView v = r.render(lookAt(eye, aim, o.up, probe, probe, o.fovDeg));
      float score = 0;
      for (uint32_t id : v.objects) score += id == uint32_t(target.id) ? 1.0f : (id < interest.size() && interest[id]) ? 0.25f : 0.0f;
      if (score > best) best = score, bestEye = eye;
    }
    if (best <= 0) {  // sees nothing of interest from anywhere tried: drawn again
      failed[size_t(pick)]++;
      continue;
    }
    Camera c = lookAt(bestEye, aim, o.up, o.width, o.height, o.fovDeg);
    {
      const MeshView v = r.render(c);
      std::vector<size_t> px(s.objects.size() + 1, 0);
      for (uint32_t id : v.objects)
        if (id < px.size()) px[id]++;
      for (size_t k = 1; k < px.size(); ++k) seen[k] += px[k] >= size_t(o.noise.minMaskPixels);
    }
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d", i);
    c.name = name;
    cams.push_back(c);
  }
  if (cams.empty()) throw std::runtime_error("the interior rig found no position that shows an object");
  return cams;
}
}  // namespace

std::vector<Camera> sceneCameras(const SceneMesh& s, const SceneDatasetOptions& o, MeshRenderer* renderer, std::string* rigUsed) {
  if (o.views < 1) throw std::runtime_error("--views must be at least 1");
  if (o.width < 8 || o.height < 8 || o.width > 8192 || o.height > 8192)
    throw std::runtime_error("--size must be between 8x8 and 8192x8192");
  std::string rig = o.rig;
  if (rig == "auto" || rig == "interior") {
    if (!renderer) throw std::runtime_error("the " + rig + " rig needs a device (a renderer of the scene) to see what its views show");
    if (rig == "auto") rig = enclosesCenter(*renderer, s) ? "interior" : "hemisphere";
  }
  if (rig == "interior") {
    try {
      std::vector<Camera> cams = interiorRig(*renderer, s, o);
      if (rigUsed) *rigUsed = rig;
      return cams;
    } catch (const std::runtime_error&) {
      if (o.rig != "auto") throw;
      rig = "hemisphere";  // auto: a closed object with no free space around its center is seen from outside
    }
  }
  if (rigUsed) *rigUsed = rig;
  const glm::vec3 center = 0.5f * (s.boundsMin + s.boundsMax);
  const float radius = 0.5f * glm::length(s.boundsMax - s.boundsMin);
  const float dist = o.distance * radius;
  glm::vec3 up = glm::normalize(o.up);
  glm::vec3 a = glm::normalize(glm::abs(up.x) < 0.9f ? glm::cross(up, glm::vec3(1, 0, 0)) : glm::cross(up, glm::vec3(0, 0, 1)));
  glm::vec3 b = glm::cross(up, a);
  std::vector<Camera> cams;
  if (rig == "gltf") {  // the file's own cameras, all of them (--views is ignored)
    if (s.cameras.empty()) throw std::runtime_error("--rig gltf: the scene has no perspective cameras");
    for (size_t i = 0; i < s.cameras.size(); ++i) {
      const SceneCamera& sc = s.cameras[i];
      Camera c;
      c.width = o.width, c.height = o.height;
      c.fy = 0.5f * float(o.height) / std::tan(0.5f * sc.yfov);
      c.fx = c.fy;  // square pixels: a file aspect ratio other than --size widens or narrows the view
      c.cx = 0.5f * float(o.width), c.cy = 0.5f * float(o.height);
      glm::mat4 c2w = sc.cameraToWorld;
      c2w[1] = -c2w[1];  // OpenGL -> OpenCV camera axes
      c2w[2] = -c2w[2];
      c.viewmat = glm::inverse(c2w);
      char name[32];
      std::snprintf(name, sizeof name, "frame_%05zu", i);
      c.name = name;
      cams.push_back(c);
    }
    return cams;
  }
  for (int i = 0; i < o.views; ++i) {
    double az, el;
    if (rig == "orbit") {
      az = 2 * M_PI * i / o.views;
      el = o.elevationDeg * M_PI / 180.0;
    } else if (rig == "hemisphere") {
      // Fibonacci spiral over elevations 10..75 degrees: even coverage, no camera straight above.
      const double golden = M_PI * (3.0 - std::sqrt(5.0));
      double t = (i + 0.5) / o.views;
      double lo = std::sin(10 * M_PI / 180), hi = std::sin(75 * M_PI / 180);
      el = std::asin(lo + (hi - lo) * t);
      az = golden * i;
    } else {
      throw std::runtime_error("--rig must be auto, hemisphere, orbit, interior or gltf, got '" + o.rig + "'");
    }
    glm::vec3 dir = float(std::cos(el)) * (float(std::cos(az)) * a + float(std::sin(az)) * b) + float(std::sin(el)) * up;
    Camera c = lookAt(center + dist * dir, center, up, o.width, o.height, o.fovDeg);
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d", i);
    c.name = name;
    cams.push_back(c);
  }
  return cams;
}

int writeSceneDataset(VulkanContext& ctx, const SceneMesh& s, const SceneDatasetOptions& o, const std::string& outDir,
                      SceneCoverage* coverageOut) {
  std::string rigUsed;
  MeshRenderer r(ctx, s);
  std::vector<Camera> cams = sceneCameras(s, o, &r, &rigUsed);
  SceneCoverage coverage;
  coverage.rig = rigUsed;
  coverage.views = int(cams.size());
  coverage.viewsPerObject.assign(s.objects.size(), 0);
  fs::path out(outDir);
  if (out.filename().empty()) out = out.parent_path();  // "DATASET/" names the same folder as "DATASET"
  for (const char* d : {"images", "depth", "instances"}) fs::create_directories(out / d);
  if (o.teacher)
    for (const char* d : {"masks", "answers"}) fs::create_directories(out / d);
  const std::vector<SurfacePoint> samples = sampleSurface(s, size_t(o.points), 0);
  const std::vector<Relation> relations = deriveRelations(s);
  TeacherStats stats;
  json frames = json::array();
  for (size_t i = 0; i < cams.size(); ++i) {
    const Camera& c = cams[i];
    MeshView v = r.render(c);
    const size_t P = size_t(c.width) * c.height;
    {
      std::vector<size_t> px(s.objects.size() + 1, 0);
      for (uint32_t id : v.objects)
        if (id <= s.objects.size()) px[id]++;
      for (size_t k = 1; k < px.size(); ++k) coverage.viewsPerObject[k - 1] += px[k] >= size_t(o.noise.minMaskPixels);
    }
    Image rgba{c.width, c.height, 4, v.rgba};
    std::vector<uint16_t> depth(P), inst(P);
    for (size_t p = 0; p < P; ++p) {
      depth[p] = uint16_t(std::min(65535.0, std::round(v.depth[p] / kDepthUnit)));
      if (v.objects[p] > 65535) throw std::runtime_error("more than 65535 objects do not fit a 16-bit instance map");
      inst[p] = uint16_t(v.objects[p]);
    }
    const std::string stem = c.name + ".png";
    savePng((out / "images" / stem).string(), rgba);
    savePng16((out / "depth" / stem).string(), c.width, c.height, 1, depth);
    savePng16((out / "instances" / stem).string(), c.width, c.height, 1, inst);
    glm::mat4 c2w = glm::inverse(c.viewmat);
    c2w[1] = -c2w[1];  // OpenCV -> OpenGL camera axes
    c2w[2] = -c2w[2];
    json frame{{"file_path", "images/" + stem},
               {"depth_file_path", "depth/" + stem},
               {"instance_file_path", "instances/" + stem},
               {"transform_matrix", matrixJson(c2w)}};
    if (o.teacher) {
      TeacherView t = simulateTeacherView(s, relations, samples, c, v.objects, v.depth, o.noise, uint32_t(i), stats);
      savePng16((out / "masks" / stem).string(), c.width, c.height, 1, t.maskMap);
      writeFileAtomic((out / "masks" / (c.name + ".marks.json")).string(),
                      json{{"image", "images/" + stem}, {"masks", t.masks}}.dump(1) + "\n");
      writeFileAtomic((out / "answers" / (c.name + ".json")).string(), t.answer.dump(2) + "\n");
      frame["mask_file_path"] = "masks/" + stem;
      frame["answer_file_path"] = "answers/" + c.name + ".json";
    }
    frames.push_back(frame);
  }
  const Camera& c0 = cams.front();
  writePointCloudPly((out / "points3D.ply").string(), samples);
  if (o.teacher) writeFileAtomic((out / "teacher.json").string(), stats.toJson(o.noise).dump(2) + "\n");
  json tj{{"camera_model", "PINHOLE"},
          {"fl_x", c0.fx},
          {"fl_y", c0.fy},
          {"cx", c0.cx},
          {"cy", c0.cy},
          {"w", c0.width},
          {"h", c0.height},
          {"depth_unit_scale_factor", kDepthUnit},
          {"ply_file_path", "points3D.ply"},
          {"frames", frames}};
  writeFileAtomic((out / "transforms.json").string(), tj.dump(2) + "\n");
  json objs = json::array();
  for (const SceneObject& ob : s.objects) {
    glm::vec3 centroid = 0.5f * (ob.bboxMin + ob.bboxMax);
    objs.push_back({{"id", ob.id},
                    {"name", ob.name},
                    {"class", ob.className},
                    {"parent", ob.parent},
                    {"bbox_min", {ob.bboxMin.x, ob.bboxMin.y, ob.bboxMin.z}},
                    {"bbox_max", {ob.bboxMax.x, ob.bboxMax.y, ob.bboxMax.z}},
                    {"centroid", {centroid.x, centroid.y, centroid.z}}});
  }
  writeFileAtomic((out / "objects.json").string(), json{{"objects", objs}}.dump(2) + "\n");
  json perObject = json::array();
  for (int id : objectsOfInterest(s))
    if (coverage.viewsPerObject[size_t(id) - 1] == 0) coverage.unseen.push_back(id);
  for (const SceneObject& ob : s.objects)
    perObject.push_back({{"id", ob.id}, {"name", ob.name}, {"views", coverage.viewsPerObject[size_t(ob.id) - 1]}});
  writeFileAtomic(
      (out / "coverage.json").string(),
      json{{"rig", coverage.rig}, {"views", coverage.views}, {"objects", perObject}, {"unseen", coverage.unseen}}.dump(1) + "\n");
  if (coverageOut) *coverageOut = coverage;
  for (const auto& [file, text] : graphFiles(sceneGraphExport(s, relations, out.filename().string())))
    writeFileAtomic((out / file).string(), text);
  std::vector<GraphNode> nodes;
  for (const SceneObject& ob : s.objects) nodes.push_back({ob.id, std::to_string(ob.id) + " " + ob.className});
  std::vector<GraphEdge> edges;
  for (const Relation& rl : relations) edges.push_back({rl.subject, rl.object, rl.predicate});
  const std::string title = "ground-truth scene graph: " + out.filename().string();
  writeFileAtomic((out / "scene_graph.svg").string(), sceneGraphSvg(nodes, edges, title));
  writeFileAtomic((out / "scene_graph.dot").string(), sceneGraphDot(nodes, edges, title));
  return int(cams.size());
}

}  // namespace splatrel
