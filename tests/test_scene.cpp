// glTF loading and the mesh renderer: a unit cube against analytic ray casting, and the Khronos samples.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <tiny_gltf.h>
#include <unistd.h>
#include <glm/gtc/matrix_transform.hpp>

#include "engine/scene/mesh_renderer.h"
#include "fields/scene/scene_dataset.h"
#include "tests/gpu_fixture.h"
#include "tests/shared_data.h"
#include "tools/scene_authoring.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
SceneMesh unitCube(const glm::vec3& center) {
  SceneMesh s;
  const glm::vec3 c[8] = {{-.5f, -.5f, -.5f}, {.5f, -.5f, -.5f}, {.5f, .5f, -.5f}, {-.5f, .5f, -.5f},
                          {-.5f, -.5f, .5f},  {.5f, -.5f, .5f},  {.5f, .5f, .5f},  {-.5f, .5f, .5f}};
  const int f[6][4] = {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 3, 7, 4}};
  for (auto& q : f) {
    uint32_t b = uint32_t(s.positions.size());
    for (int k = 0; k < 4; ++k) {
      s.positions.push_back(c[q[k]] + center);
      s.normals.push_back(glm::vec3(0, 1, 0));
      s.uvs.push_back(glm::vec2(0));
    }
    s.triangles.push_back({b, b + 1, b + 2});
    s.triangles.push_back({b, b + 2, b + 3});
    for (int k = 0; k < 2; ++k) {
      s.triangleMaterial.push_back(0);
      s.triangleObject.push_back(1);
    }
  }
  s.materials.push_back(SceneMaterial{glm::vec4(0.8f, 0.2f, 0.1f, 1.0f), -1});
  SceneObject o;
  o.id = 1;
  o.name = "cube";
  s.objects.push_back(o);
  return s;
}

Camera lookAtCamera(const glm::vec3& eye, const glm::vec3& target, int w, int h, float f) {
  Camera c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = f;
  c.cx = 0.5f * w;
  c.cy = 0.5f * h;
  c.viewmat = lookAtView(eye, target, glm::vec3(0, -1, 0));  // OpenCV: z forward, y down
  return c;
}

// Entry distance along the camera ray (as camera z) of the box, or -1.
double rayBox(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& lo, const glm::dvec3& hi) {
  double t0 = -1e30, t1 = 1e30;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (o[a] < lo[a] || o[a] > hi[a]) return -1;
      continue;
    }
    double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
    t0 = std::max(t0, std::min(ta, tb));
    t1 = std::min(t1, std::max(ta, tb));
  }
  return (t1 >= t0 && t0 > 0) ? t0 : -1;
}
}  // namespace

TEST_CASE("a unit cube renders the analytic pixel set and depth", "[scene]") {
  VulkanContext& ctx = test::gpu();
  const glm::vec3 center(0.2f, -0.1f, 0.3f);
  SceneMesh cube = unitCube(center);
  MeshRenderer r(ctx, cube);
  Camera cam = lookAtCamera(glm::vec3(2.1f, 1.4f, -2.6f), center, 160, 120, 150.0f);
  MeshView v = r.render(cam);
  glm::dmat4 c2w = glm::inverse(glm::dmat4(cam.viewmat));
  glm::dvec3 o(c2w[3]);
  size_t inter = 0, uni = 0, depthBad = 0, idBad = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      glm::dvec3 rc((x + 0.5 - cam.cx) / cam.fx, (y + 0.5 - cam.cy) / cam.fy, 1.0);
      glm::dvec3 d = glm::dmat3(c2w) * rc;  // z component 1 in camera space: t is the camera z
      double t = rayBox(o, d, glm::dvec3(center) - 0.5, glm::dvec3(center) + 0.5);
      size_t p = size_t(y) * cam.width + x;
      bool hit = v.objects[p] != 0, want = t > 0;
      inter += hit && want;
      uni += hit || want;
      if (hit && want && std::abs(v.depth[p] - t) > 1e-3) ++depthBad;
      if ((v.objects[p] != 0) != (v.depth[p] > 0)) ++idBad;
    }
  double iou = double(inter) / double(uni);
  INFO("IoU " << iou << ", " << inter << " pixels");
  CHECK(inter > 2000);
  CHECK(iou > 0.99);
  CHECK(depthBad == 0);
  CHECK(idBad == 0);
  // Camera inside the near range of a face: near-plane clipping keeps the rest of the cube.
  Camera close = lookAtCamera(glm::vec3(0.2f, -0.1f, -0.205f), center, 64, 64, 40.0f);
  MeshView vc = r.render(close);
  size_t covered = 0;
  for (uint32_t id : vc.objects) covered += id != 0;
  CHECK(covered == vc.objects.size());
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("large triangles cover the frame at 512x512: a full-frame quad and a near-clipped floor against a CPU reference", "[scene]") {
  // One invocation per triangle once walked the triangle's whole screen box; llvmpipe ends an invocation's loops
  // after 65535 iterations, so a triangle covering most of 512x512 stopped part way (holes in rows). Now the host
  // bins triangles into 32x32 tiles.
  VulkanContext& ctx = test::gpu();
  SceneMesh s;
  auto quad = [&](glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d, uint32_t object) {
    const uint32_t base = uint32_t(s.positions.size());
    for (const glm::vec3& p : {a, b, c, d})
      s.positions.push_back(p), s.normals.push_back(glm::vec3(0, 1, 0)), s.uvs.push_back(glm::vec2(0));
    s.triangles.push_back({base, base + 1, base + 2});
    s.triangles.push_back({base, base + 2, base + 3});
    for (int k = 0; k < 2; ++k) s.triangleMaterial.push_back(0), s.triangleObject.push_back(object);
  };
  quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0}, 1);      // a wall in the plane z = 0
  quad({-50, -1, -50}, {50, -1, -50}, {50, -1, 50}, {-50, -1, 50}, 2);  // a floor at y = -1
  s.materials.push_back(SceneMaterial{glm::vec4(0.5f, 0.5f, 0.5f, 1.0f), -1});
  for (uint32_t id : {1u, 2u}) {
    SceneObject o;
    o.id = id;
    o.name = id == 1 ? "wall" : "floor";
    s.objects.push_back(o);
  }
  MeshRenderer r(ctx, s);
  // The CPU reference: every pixel's ray (double precision) against the floor (y = -1, |x|, |z| <= 50) and the
  // wall (z = 0, |x|, |y| <= 20); nearest hit beyond the near plane. Returns the pixels that differ.
  auto compare = [&](const Camera& cam, const MeshView& v, size_t* covered) {
    const glm::dmat4 c2w = glm::inverse(glm::dmat4(cam.viewmat));
    const glm::dvec3 o(c2w[3]);
    size_t wrong = 0, depthBad = 0;
    *covered = 0;
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) {
        const glm::dvec3 d = glm::dmat3(c2w) * glm::dvec3((x + 0.5 - cam.cx) / cam.fx, (y + 0.5 - cam.cy) / cam.fy, 1.0);
        double best = 1e30;
        uint32_t id = 0;
        if (d.y < 0) {
          const double t = (-1.0 - o.y) / d.y;
          const glm::dvec3 h = o + t * d;
          if (t > 0.01 && std::abs(h.x) <= 50 && std::abs(h.z) <= 50 && t < best) best = t, id = 2;
        }
        if (d.z > 0) {
          const double t = (0.0 - o.z) / d.z;
          const glm::dvec3 h = o + t * d;
          if (t > 0.01 && std::abs(h.x) <= 20 && std::abs(h.y) <= 20 && t < best) best = t, id = 1;
        }
        const size_t p = size_t(y) * size_t(cam.width) + size_t(x);
        *covered += v.objects[p] != 0;
        wrong += v.objects[p] != id;
        depthBad += id != 0 && v.objects[p] == id && std::abs(v.depth[p] - best) > 1e-3 * best;
      }
    CHECK(depthBad == 0);
    return wrong;
  };
  // Facing the wall from 2 m: the wall behind the floor's near part fills the frame.
  Camera front = lookAtCamera(glm::vec3(0, 0, -2), glm::vec3(0, 0, 0), 512, 512, 300.0f);
  const auto pairs = meshTilePairs(s.positions, s.triangles, front);
  size_t wallPairs = 0;
  for (const auto& pr : pairs) wallPairs += pr.x < 2;
  CHECK(wallPairs == 2 * 16 * 16);  // each wall triangle's box is the frame: 16 x 16 tiles
  size_t covered = 0;
  const size_t wrongFront = compare(front, r.render(front), &covered);
  INFO("front: covered " << covered << ", differing " << wrongFront);
  CHECK(covered == size_t(512) * 512);
  CHECK(wrongFront <= 512);  // at most a row's worth along the wall-floor seam
  // Standing on the floor at eye height, looking down at it: the floor's triangles reach behind the camera (near
  // clipped) and cover most of the frame.
  Camera eye = lookAtCamera(glm::vec3(0.3f, 0.6f, -10.0f), glm::vec3(0.5f, -1.0f, -7.0f), 512, 512, 220.0f);
  const size_t wrongEye = compare(eye, r.render(eye), &covered);
  INFO("eye: covered " << covered << ", differing " << wrongEye);
  CHECK(covered > 100000);
  CHECK(wrongEye <= 512);
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("colors: a factor-only material renders its sRGB-encoded base color, an sRGB texel comes back as it was", "[scene]") {
  VulkanContext& ctx = test::gpu();
  SceneMesh s;
  // Two quads facing the camera (the plane z = 0), the light along their normal: shading is 1.
  auto quad = [&](float x0, float x1, uint32_t material, uint32_t object) {
    const uint32_t base = uint32_t(s.positions.size());
    for (const glm::vec3& p : {glm::vec3(x0, -1, 0), glm::vec3(x1, -1, 0), glm::vec3(x1, 1, 0), glm::vec3(x0, 1, 0)})
      s.positions.push_back(p), s.normals.push_back(glm::vec3(0, 0, -1)), s.uvs.push_back(glm::vec2(0.5f));
    s.triangles.push_back({base, base + 1, base + 2});
    s.triangles.push_back({base, base + 2, base + 3});
    for (int k = 0; k < 2; ++k) s.triangleMaterial.push_back(material), s.triangleObject.push_back(object);
  };
  quad(-1, 0, 0, 1);
  quad(0, 1, 1, 2);
  s.materials.push_back(SceneMaterial{glm::vec4(0.2f, 0.5f, 0.05f, 1.0f), -1});  // linear factors
  s.materials.push_back(SceneMaterial{glm::vec4(1.0f), 0});
  s.textures.push_back(SceneTexture{1, 1, {uint32_t(128) | uint32_t(64) << 8 | uint32_t(200) << 16 | 255u << 24}});
  for (uint32_t id : {1u, 2u}) {
    SceneObject o;
    o.id = id;
    o.name = "quad" + std::to_string(id);
    s.objects.push_back(o);
  }
  MeshRenderer r(ctx, s);
  const Camera cam = lookAtCamera(glm::vec3(0, 0, -2), glm::vec3(0, 0, 0), 64, 32, 30.0f);
  const MeshView v = r.render(cam, glm::vec3(0, 0, -1), 0.35f);
  const size_t left = size_t(16) * 64 + 20, right = size_t(16) * 64 + 44;
  REQUIRE(v.objects[left] == 1);
  REQUIRE(v.objects[right] == 2);
  // sRGB of 0.2, 0.5, 0.05: 0.4845, 0.7354, 0.2474 (not the factors themselves: they are linear).
  CHECK(v.rgba[left * 4 + 0] == Approx(0.4845f).margin(2e-3));
  CHECK(v.rgba[left * 4 + 1] == Approx(0.7354f).margin(2e-3));
  CHECK(v.rgba[left * 4 + 2] == Approx(0.2474f).margin(2e-3));
  CHECK(v.rgba[right * 4 + 0] == Approx(128.0f / 255.0f).margin(2e-3));
  CHECK(v.rgba[right * 4 + 1] == Approx(64.0f / 255.0f).margin(2e-3));
  CHECK(v.rgba[right * 4 + 2] == Approx(200.0f / 255.0f).margin(2e-3));
  // The point cloud's colors: the same encoding.
  const auto pts = sampleSurface(s, 200, 3);
  for (const auto& p : pts) {
    const glm::vec3 want = p.object == 1 ? glm::vec3(0.4845f, 0.7354f, 0.2474f) : glm::vec3(128, 64, 200) / 255.0f;
    CHECK(glm::length(p.color - want) < 3e-3f);
  }
  CHECK(linearToSrgb(srgbToLinear(0.3f)) == Approx(0.3f).margin(1e-6));
  // Vertex colors are linear too: a white factor times COLOR_0 = (0.2, 0.5, 0.05) is the same sRGB color.
  s.materials[0].baseColor = glm::vec4(1.0f);
  s.colors.assign(s.positions.size(), glm::vec3(1.0f));
  for (int k = 0; k < 4; ++k) s.colors[size_t(k)] = glm::vec3(0.2f, 0.5f, 0.05f);
  MeshRenderer rc(ctx, s);
  const MeshView vc = rc.render(cam, glm::vec3(0, 0, -1), 0.35f);
  CHECK(vc.rgba[left * 4 + 0] == Approx(0.4845f).margin(2e-3));
  CHECK(vc.rgba[left * 4 + 1] == Approx(0.7354f).margin(2e-3));
  CHECK(vc.rgba[left * 4 + 2] == Approx(0.2474f).margin(2e-3));
  CHECK(vc.rgba[right * 4 + 0] == Approx(128.0f / 255.0f).margin(2e-3));
  for (const auto& p : sampleSurface(s, 100, 5))
    if (p.object == 1) CHECK(glm::length(p.color - glm::vec3(0.4845f, 0.7354f, 0.2474f)) < 3e-3f);
  CHECK(ctx.validationMessages() == 0);
}

namespace {
// A closed room (floor, ceiling, four walls: thin boxes) 6 x 3 x 5 with furniture: a table with three cups, a
// shelf against a wall, a sofa. Object ids in order of addition.
SceneMesh closedRoom() {
  SceneMesh s;
  s.materials.push_back(SceneMaterial{glm::vec4(0.6f, 0.6f, 0.6f, 1.0f), -1});
  auto box = [&](const char* name, glm::vec3 lo, glm::vec3 hi) {
    const uint32_t id = uint32_t(s.objects.size() + 1), base = uint32_t(s.positions.size());
    for (int k = 0; k < 8; ++k) {
      s.positions.push_back(glm::vec3(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z));
      s.normals.push_back(glm::vec3(0, 1, 0));
      s.uvs.push_back(glm::vec2(0));
    }
    const int f[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
    for (auto& q : f) {
      s.triangles.push_back({base + q[0], base + q[1], base + q[2]});
      s.triangles.push_back({base + q[0], base + q[2], base + q[3]});
      for (int k = 0; k < 2; ++k) s.triangleMaterial.push_back(0), s.triangleObject.push_back(id);
    }
    SceneObject o;
    o.id = int(id);
    o.name = name;
    o.className = name;
    o.bboxMin = lo, o.bboxMax = hi;
    s.objects.push_back(o);
    s.boundsMin = glm::min(s.boundsMin, lo), s.boundsMax = glm::max(s.boundsMax, hi);
  };
  box("floor", {-3, -0.1f, -2.5f}, {3, 0, 2.5f});
  box("ceiling", {-3, 3, -2.5f}, {3, 3.1f, 2.5f});
  box("wall", {-3.1f, 0, -2.5f}, {-3, 3, 2.5f});
  box("wall", {3, 0, -2.5f}, {3.1f, 3, 2.5f});
  box("wall", {-3, 0, -2.6f}, {3, 3, -2.5f});
  box("wall", {-3, 0, 2.5f}, {3, 3, 2.6f});
  box("table", {-0.6f, 0, -0.4f}, {0.6f, 0.75f, 0.4f});
  box("cup", {-0.3f, 0.75f, -0.1f}, {-0.22f, 0.85f, -0.02f});
  box("cup", {0.1f, 0.75f, 0.1f}, {0.18f, 0.85f, 0.18f});
  box("cup", {0.35f, 0.75f, -0.2f}, {0.43f, 0.85f, -0.12f});
  box("shelf", {-1.0f, 0, -2.5f}, {1.0f, 1.8f, -2.1f});
  box("sofa", {1.8f, 0, 0.5f}, {2.9f, 0.8f, 2.3f});
  s.nodeCount = s.objects.size();
  return s;
}
}  // namespace

TEST_CASE("a closed room: the auto rig puts every camera inside and every object in >= 5 of 30 views, the hemisphere rig sees none",
          "[scene]") {
  VulkanContext& ctx = test::gpu();
  const SceneMesh room = closedRoom();
  MeshRenderer renderer(ctx, room);
  CHECK(enclosesCenter(renderer, room));
  const std::vector<int> interest = objectsOfInterest(room);
  CHECK(interest == std::vector<int>{7, 8, 9, 10, 11, 12});  // not the floor, ceiling or walls
  SceneDatasetOptions o;
  o.views = 30;
  o.width = o.height = 64;
  o.teacher = false;
  std::string rig;
  const std::vector<Camera> cams = sceneCameras(room, o, &renderer, &rig);
  CHECK(rig == "interior");
  REQUIRE(cams.size() == 30);
  for (const Camera& c : cams) {
    const glm::vec3 e = c.center();
    INFO("camera at " << e.x << " " << e.y << " " << e.z);
    CHECK((e.x > -3 && e.x < 3 && e.y > 0 && e.y < 3 && e.z > -2.5f && e.z < 2.5f));
  }
  const fs::path dir = fs::temp_directory_path() / ("splatrel_room_" + std::to_string(::getpid()));
  SceneCoverage cov;
  writeSceneDataset(ctx, room, o, (dir / "interior").string(), &cov);
  CHECK(cov.rig == "interior");
  CHECK(cov.unseen.empty());
  for (int id : interest) {
    INFO("object " << id << " " << room.objects[size_t(id) - 1].name);
    CHECK(cov.viewsPerObject[size_t(id) - 1] >= 5);
  }
  CHECK(fs::exists(dir / "interior" / "coverage.json"));
  // The hemisphere rig sits outside: it sees the walls and the ceiling, none of the furniture.
  o.rig = "hemisphere";
  SceneCoverage out;
  writeSceneDataset(ctx, room, o, (dir / "outside").string(), &out);
  CHECK(out.unseen.size() == interest.size());
  // Without a device the rigs that look need one.
  o.rig = "interior";
  CHECK_THROWS_WITH(sceneCameras(room, o), Catch::Contains("needs a device"));
  fs::remove_all(dir);
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("the Khronos glTF samples load with warnings and render", "[scene]") {
  REQUIRE_SHARED_DATA(dir, "gltf");
  VulkanContext& ctx = test::gpu();
  struct Sample {
    const char* file;
    size_t nodes;
  };
  for (Sample s : {Sample{"/GlassVaseFlowers/glTF/GlassVaseFlowers.gltf", 4}, Sample{"/ToyCar/glTF/ToyCar.gltf", 11}}) {
    SceneMesh m = loadGltfScene(dir + s.file);
    INFO(s.file);
    CHECK(m.nodeCount == s.nodes);
    CHECK(!m.objects.empty());
    CHECK(!m.warnings.empty());  // KHR_materials_* extensions
    glm::vec3 ext = m.boundsMax - m.boundsMin;
    CHECK(std::isfinite(ext.x));
    CHECK(glm::length(ext) > 0.0f);
    CHECK(glm::length(ext) < 100.0f);
    glm::vec3 c = 0.5f * (m.boundsMin + m.boundsMax);
    float radius = 0.5f * glm::length(ext);
    MeshRenderer r(ctx, m);
    MeshView v = r.render(lookAtCamera(c + glm::vec3(0.3f, 0.5f, 1.0f) * (2.2f * radius / 1.18f), c, 96, 96, 100.0f));
    size_t covered = 0;
    double lum = 0;
    for (size_t p = 0; p < v.objects.size(); ++p)
      if (v.objects[p]) {
        ++covered;
        lum += v.rgba[p * 4] + v.rgba[p * 4 + 1] + v.rgba[p * 4 + 2];
      }
    CHECK(covered > 500);
    CHECK(lum / double(std::max<size_t>(1, covered)) > 0.05);  // shaded, not black
  }
  // ToyCar carries 8 perspective cameras: `--rig gltf` renders from each, and each sees the car.
  SceneMesh car = loadGltfScene(dir + "/ToyCar/glTF/ToyCar.gltf");
  REQUIRE(car.cameras.size() == 8);
  SceneDatasetOptions o;
  o.rig = "gltf";
  o.width = 64, o.height = 48;
  auto cams = sceneCameras(car, o);
  REQUIRE(cams.size() == 8);
  MeshRenderer r(ctx, car);
  for (size_t i = 0; i < cams.size(); ++i) {
    CHECK(glm::length(cams[i].center() - glm::vec3(car.cameras[i].cameraToWorld[3])) < 1e-4f * (1 + glm::length(cams[i].center())));
    CHECK(cams[i].fy == Approx(24.0f / std::tan(0.5f * car.cameras[i].yfov)));
    MeshView v = r.render(cams[i]);
    size_t covered = size_t(std::count_if(v.objects.begin(), v.objects.end(), [](uint32_t id) { return id != 0; }));
    CHECK(covered > 64 * 48 / 20);
  }
  SceneMesh vase = loadGltfScene(dir + "/GlassVaseFlowers/glTF/GlassVaseFlowers.gltf");
  CHECK_THROWS_WITH(sceneCameras(vase, o), Catch::Contains("no perspective cameras"));
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("textures past the renderer's budget: the largest halved by a 2x2 box filter until they fit, with a warning", "[scene]") {
  SceneMesh s;
  auto texture = [](int w, int h) {
    SceneTexture t{w, h, std::vector<uint32_t>(size_t(w) * h)};
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) t.rgba8[size_t(y) * w + x] = uint32_t((x * 7 + y) & 0xFF) | uint32_t(x & 0xFF) << 8 | 0xFF000000u;
    return t;
  };
  s.textures = {texture(64, 32), texture(16, 16), texture(33, 9)};
  const SceneTexture before = s.textures[0];
  limitSceneTexels(s, 64 * 32 + 256 + 297);  // everything fits: nothing changes
  CHECK(s.warnings.empty());
  CHECK(s.textures[0].width == 64);
  limitSceneTexels(s, 1200);  // 2601 texels: the 64x32 goes to 32x16 (1065 in all)
  REQUIRE(s.warnings.size() == 1);
  CHECK(s.warnings[0].find("halved 1 times") != std::string::npos);
  CHECK(s.textures[0].width == 32);
  CHECK(s.textures[0].height == 16);
  CHECK(s.textures[1].width == 16);
  CHECK(s.textures[2].width == 33);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 32; ++x)
      for (int k = 0; k < 4; ++k) {
        uint32_t sum = 0;
        for (int d = 0; d < 4; ++d) sum += (before.rgba8[size_t(2 * y + d / 2) * 64 + 2 * x + d % 2] >> (8 * k)) & 0xFFu;
        CHECK(((s.textures[0].rgba8[size_t(y) * 32 + x] >> (8 * k)) & 0xFFu) == (sum + 2) / 4);
      }
  limitSceneTexels(s, 400);  // then the 33x9 (297) and the 32x16 (512) in turn, largest first
  CHECK(s.textures[0].width * s.textures[0].height + s.textures[1].width * s.textures[1].height +
            s.textures[2].width * s.textures[2].height <=
        400);
}

TEST_CASE("the studio: third-party models composed into one room load with base color textures within the budget and render", "[scene]") {
  REQUIRE_SHARED_DATA(dir, "gltf");
  VulkanContext& ctx = test::gpu();
  const std::string out = std::filesystem::temp_directory_path() / ("splatrel_studio_scene_" + std::to_string(::getpid()));
  const SceneMesh s = loadGltfScene(writeStudio(out, dir));
  CHECK(s.objects.size() == 41);
  CHECK(s.triangles.size() > 100000);
  size_t texels = 0;
  for (const auto& t : s.textures) texels += t.rgba8.size();
  CHECK(texels <= kSceneMaxTexels);
  CHECK(std::any_of(s.warnings.begin(), s.warnings.end(), [](const std::string& w) { return w.find("halved") != std::string::npos; }));
  std::vector<size_t> trianglesOf(s.objects.size() + 1, 0);
  for (uint32_t o : s.triangleObject) trianglesOf[o]++;
  for (const auto& o : s.objects) {
    INFO(o.name);
    CHECK(trianglesOf[size_t(o.id)] > 0);
  }
  // The sofa (GlamVelvetSofa) at its real size: 2.19 m long, turned along the left wall.
  const auto sofa = std::find_if(s.objects.begin(), s.objects.end(), [](const SceneObject& o) { return o.name == "sofa"; });
  REQUIRE(sofa != s.objects.end());
  CHECK(sofa->bboxMax.z - sofa->bboxMin.z == Approx(2.188f).margin(0.01));
  MeshRenderer r(ctx, s);
  const MeshView v = r.render(lookAtCamera(glm::vec3(1.5f, 1.6f, 1.2f), glm::vec3(-1.0f, 0.5f, 0.0f), 96, 96, 70.0f));
  std::set<uint32_t> seen(v.objects.begin(), v.objects.end());
  CHECK(seen.count(uint32_t(sofa->id)) == 1);
  CHECK(seen.size() >= 8);
  CHECK(ctx.validationMessages() == 0);
  std::filesystem::remove_all(out);
}

TEST_CASE("a .glb file loads the same scene as its .gltf", "[scene]") {
  const std::string src = std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/kitchen.gltf";
  tinygltf::Model model;
  tinygltf::TinyGLTF io;
  std::string err, warn;
  REQUIRE(io.LoadASCIIFromFile(&model, &err, &warn, src));
  const std::string glb = (std::filesystem::temp_directory_path() / ("splatrel_kitchen_" + std::to_string(::getpid()) + ".glb")).string();
  REQUIRE(io.WriteGltfSceneToFile(&model, glb, true, true, false, true));
  SceneMesh a = loadGltfScene(src), b = loadGltfScene(glb);
  std::filesystem::remove(glb);
  REQUIRE(b.objects.size() == a.objects.size());
  CHECK(b.triangles.size() == a.triangles.size());
  CHECK(b.positions == a.positions);
  for (size_t i = 0; i < a.objects.size(); ++i) {
    CHECK(b.objects[i].name == a.objects[i].name);
    CHECK(b.objects[i].className == a.objects[i].className);
  }
  CHECK_THROWS_WITH(loadGltfScene(glb), Catch::Contains(glb));
}

TEST_CASE("the lounge (a closed room): the default rig stays inside, every object is in >= 5 of 100 views, no surface holes",
          "[scene][slow]") {
  VulkanContext& ctx = test::gpu();
  const SceneMesh s = loadGltfScene(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/lounge.gltf");
  REQUIRE(s.objects.size() >= 40);
  MeshRenderer renderer(ctx, s);
  SceneDatasetOptions o;  // the defaults but the size: the main job's 192x192
  o.views = 100;
  o.width = o.height = 192;
  o.teacher = false;
  std::string rig;
  const std::vector<Camera> cams = sceneCameras(s, o, &renderer, &rig);
  CHECK(rig == "interior");
  REQUIRE(cams.size() == 100);
  size_t holes = 0;
  for (const Camera& c : cams) {  // inside the walls (x +-2.5, z +-2, floor 0 to ceiling 2.6)
    const glm::vec3 e = c.center();
    INFO("camera at " << e.x << " " << e.y << " " << e.z);
    CHECK((e.x > -2.5f && e.x < 2.5f && e.y > 0 && e.y < 2.6f && e.z > -2.0f && e.z < 2.0f));
  }
  for (size_t k = 0; k < cams.size(); k += 10) {  // a closed room leaves no pixel without a surface, at 512x512 too
    Camera big = cams[k];
    const float f = 512.0f / float(big.width);
    big.width = big.height = 512;
    big.fx *= f, big.fy *= f, big.cx *= f, big.cy *= f;
    for (uint32_t id : renderer.render(big).objects) holes += id == 0;
  }
  CHECK(holes == 0);
  const fs::path dir = fs::temp_directory_path() / ("splatrel_lounge_" + std::to_string(::getpid()));
  SceneCoverage cov;
  writeSceneDataset(ctx, s, o, dir.string(), &cov);
  for (const SceneObject& ob : s.objects) {
    INFO(ob.name);
    CHECK(cov.viewsPerObject[size_t(ob.id) - 1] >= 5);
  }
  fs::remove_all(dir);
  CHECK(ctx.validationMessages() == 0);
}
