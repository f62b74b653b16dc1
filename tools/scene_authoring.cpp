#include "tools/scene_authoring.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <stdexcept>

#include <glm/glm.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include "engine/io/base64.h"
#include "engine/io/image_io.h"
#include "engine/scene/scene_mesh.h"

namespace splatrel {

namespace {
using nlohmann::json;

// Accumulates meshes, materials and nodes of one glTF file.
class GltfBuilder {
 public:
  // A box mesh of size (sx, sy, sz) centered at the origin; cached by size and material unless `copy`: exporters
  // write identical objects as separate meshes with the same vertices (one mesh each).
  int box(glm::vec3 size, int material, bool copy = false) { return mesh("box", {{size, glm::vec3(0.0f)}}, material, copy); }
  // A cylinder of radius r and height h along y, base at y = 0 (cups, lamps, legs).
  int cylinder(float r, float h, int material, bool copy = false) {
    return mesh("cyl", {{glm::vec3(r, h, r), glm::vec3(0.0f)}}, material, copy);
  }
  // One mesh of several boxes (size, center): a sofa, a door frame, a bookcase exported as one object.
  int boxes(const std::vector<std::pair<glm::vec3, glm::vec3>>& parts, int material) { return mesh("boxes", parts, material, false); }
  // `color` is the color as seen on screen (sRGB-encoded); glTF stores base color factors linear.
  int material(const std::string& name, glm::vec3 color) {
    const glm::vec3 f(srgbToLinear(color.r), srgbToLinear(color.g), srgbToLinear(color.b));
    materials_.push_back(
        {{"name", name},
         {"pbrMetallicRoughness", {{"baseColorFactor", {f.r, f.g, f.b, 1.0}}, {"metallicFactor", 0.0}, {"roughnessFactor", 0.8}}}});
    return int(materials_.size()) - 1;
  }
  // A node; cls empty = part geometry without an object identity of its own.
  int node(const std::string& name, const std::string& cls, int meshIndex, glm::vec3 t, float yawDeg = 0, json rel = json()) {
    json n{{"name", name}, {"translation", {t.x, t.y, t.z}}};
    if (yawDeg != 0) {
      double a = yawDeg * M_PI / 360.0;
      n["rotation"] = {0.0, std::sin(a), 0.0, std::cos(a)};
    }
    if (meshIndex >= 0) n["mesh"] = meshIndex;
    if (!cls.empty()) {
      n["extras"] = {{"class", cls}};
      if (!rel.is_null()) n["extras"]["relationships"] = rel;
    }
    nodes_.push_back(n);
    return int(nodes_.size()) - 1;
  }
  void child(int parent, int c) {
    nodes_[parent]["children"].push_back(c);
    isChild_.push_back(c);
  }
  // Another glTF file's nodes (the third-party models of ../shared/data/gltf): its meshes, materials and base
  // color textures taken in (other textures, extensions, morph targets and alpha modes dropped: the scene loader
  // reads none of them), its buffers and those images copied beside the written file under `folder`.
  struct Model {
    std::vector<std::string> names;  // per node of the file ("#k" when unnamed)
    std::vector<int> mesh;           // this builder's mesh index, -1 = none
    std::vector<glm::mat4> world;    // the node's matrix in the file's default scene
  };
  Model import(const std::string& path, const std::string& folder) {
    const std::filesystem::path src = std::filesystem::path(path).parent_path();
    const json g = json::parse(readFileBytes(path));
    auto copyUri = [&](json& item) {
      const std::string uri = item.value("uri", "");
      if (uri.empty() || uri.rfind("data:", 0) == 0) return;
      const std::string rel = folder + "/" + std::filesystem::path(uri).lexically_normal().string();
      copies_.push_back({(src / uri).string(), rel});
      item["uri"] = rel;
    };
    const int bufOff = 1 + int(buffers_.size()), viewOff = int(views_.size()), accOff = int(accessors_.size());
    for (json b : g.value("buffers", json::array())) copyUri(b), buffers_.push_back(b);
    for (json v : g.value("bufferViews", json::array())) v["buffer"] = v["buffer"].get<int>() + bufOff, views_.push_back(v);
    for (json a : g.value("accessors", json::array())) {
      if (a.contains("sparse")) throw std::runtime_error(path + ": sparse accessors are not imported");
      if (a.contains("bufferView")) a["bufferView"] = a["bufferView"].get<int>() + viewOff;
      accessors_.push_back(a);
    }
    // Materials keep their base color; only the textures those use come along, with their images.
    std::map<int, int> textureOf, imageOf;
    const int matOff = int(materials_.size());
    for (const json& m : g.value("materials", json::array())) {
      json out{{"name", m.value("name", "")}, {"pbrMetallicRoughness", json::object()}};
      const json pbr = m.value("pbrMetallicRoughness", json::object());
      if (pbr.contains("baseColorFactor")) out["pbrMetallicRoughness"]["baseColorFactor"] = pbr["baseColorFactor"];
      if (pbr.contains("baseColorTexture")) {
        const json& t = g.at("textures").at(pbr["baseColorTexture"].at("index").get<size_t>());
        const int source = t.at("source").get<int>();
        if (!imageOf.count(source)) {
          json img = g.at("images").at(size_t(source));
          if (img.contains("bufferView")) img["bufferView"] = img["bufferView"].get<int>() + viewOff;
          copyUri(img);
          img.erase("name");
          images_.push_back(img);
          imageOf[source] = int(images_.size()) - 1;
        }
        const int key = pbr["baseColorTexture"]["index"].get<int>();
        if (!textureOf.count(key)) {
          textures_.push_back({{"source", imageOf[source]}});
          textureOf[key] = int(textures_.size()) - 1;
        }
        out["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", textureOf[key]},
                                                           {"texCoord", pbr["baseColorTexture"].value("texCoord", 0)}};
      }
      materials_.push_back(out);
    }
    Model model;
    std::vector<int> meshOf;
    for (const json& m : g.value("meshes", json::array())) {
      json out{{"name", m.value("name", "")}, {"primitives", json::array()}};
      for (const json& p : m.at("primitives")) {
        json q{{"attributes", json::object()}};
        for (const auto& [k, v] : p.at("attributes").items()) q["attributes"][k] = v.get<int>() + accOff;
        if (p.contains("indices")) q["indices"] = p["indices"].get<int>() + accOff;
        if (p.contains("material")) q["material"] = p["material"].get<int>() + matOff;
        if (p.contains("mode")) q["mode"] = p["mode"];
        out["primitives"].push_back(q);
      }
      meshes_.push_back(out);
      meshOf.push_back(int(meshes_.size()) - 1);
    }
    const json& nodes = g.at("nodes");
    model.names.resize(nodes.size());
    model.mesh.assign(nodes.size(), -1);
    model.world.assign(nodes.size(), glm::mat4(1.0f));
    std::function<void(int, glm::mat4)> walk = [&](int i, glm::mat4 parent) {
      const json& n = nodes.at(size_t(i));
      glm::mat4 local(1.0f);
      if (n.contains("matrix")) {
        for (int k = 0; k < 16; ++k) local[k / 4][k % 4] = n["matrix"][size_t(k)].get<float>();
      } else {
        const json t = n.value("translation", json{0, 0, 0}), r = n.value("rotation", json{0, 0, 0, 1}),
                   sc = n.value("scale", json{1, 1, 1});
        const glm::quat q(r[3].get<float>(), r[0].get<float>(), r[1].get<float>(), r[2].get<float>());
        local = glm::translate(glm::mat4(1.0f), glm::vec3(t[0].get<float>(), t[1].get<float>(), t[2].get<float>())) * glm::mat4_cast(q) *
                glm::scale(glm::mat4(1.0f), glm::vec3(sc[0].get<float>(), sc[1].get<float>(), sc[2].get<float>()));
      }
      model.world[size_t(i)] = parent * local;
      model.names[size_t(i)] = n.value("name", "#" + std::to_string(i));
      if (n.contains("mesh")) model.mesh[size_t(i)] = meshOf.at(n["mesh"].get<size_t>());
      for (const json& c : n.value("children", json::array())) walk(c.get<int>(), model.world[size_t(i)]);
    };
    for (const json& r : g.at("scenes").at(size_t(g.value("scene", 0))).at("nodes")) walk(r.get<int>(), glm::mat4(1.0f));
    return model;
  }
  // An object made of an imported model's nodes (each its mesh at its matrix in the file, without its children):
  // node `name` of class `cls` at t, turned by yawDeg about y.
  int place(const Model& m, const std::vector<std::string>& parts, const std::string& name, const std::string& cls, glm::vec3 t,
            float yawDeg = 0, json rel = json()) {
    const int o = node(name, cls, -1, t, yawDeg, rel);
    for (const std::string& p : parts) {
      const auto it = std::find(m.names.begin(), m.names.end(), p);
      if (it == m.names.end()) throw std::runtime_error("imported model has no node '" + p + "'");
      const size_t i = size_t(it - m.names.begin());
      json n{{"name", name + "_" + std::to_string(i)}, {"matrix", json::array()}};
      for (int k = 0; k < 16; ++k) n["matrix"].push_back(m.world[i][k / 4][k % 4]);
      if (m.mesh[i] >= 0) n["mesh"] = m.mesh[i];
      nodes_.push_back(n);
      child(o, int(nodes_.size()) - 1);
    }
    return o;
  }
  void save(const std::string& path) const {
    json scene{{"nodes", json::array()}};
    for (int i = 0; i < int(nodes_.size()); ++i)
      if (std::find(isChild_.begin(), isChild_.end(), i) == isChild_.end()) scene["nodes"].push_back(i);
    json j{{"asset", {{"version", "2.0"}, {"generator", "splatrel make-scenes"}}},
           {"scene", 0},
           {"scenes", {scene}},
           {"nodes", nodes_},
           {"meshes", meshes_},
           {"materials", materials_},
           {"accessors", accessors_},
           {"bufferViews", views_},
           {"buffers",
            {{{"byteLength", data_.size()},
              {"uri", "data:application/octet-stream;base64," +
                          base64Encode(std::string_view(reinterpret_cast<const char*>(data_.data()), data_.size()))}}}}};
    for (const json& b : buffers_) j["buffers"].push_back(b);
    if (!images_.empty()) j["images"] = images_, j["textures"] = textures_;
    const std::filesystem::path dir = std::filesystem::path(path).parent_path();
    for (const auto& [from, rel] : copies_) {
      std::filesystem::create_directories((dir / rel).parent_path());
      std::filesystem::copy_file(from, dir / rel, std::filesystem::copy_options::overwrite_existing);
    }
    writeFileAtomic(path, j.dump(1) + "\n");
  }

 private:
  int addView(const void* p, size_t bytes, int target) {
    while (data_.size() % 4) data_.push_back(0);
    size_t off = data_.size();
    data_.resize(off + bytes);
    std::memcpy(data_.data() + off, p, bytes);
    views_.push_back({{"buffer", 0}, {"byteOffset", off}, {"byteLength", bytes}, {"target", target}});
    return int(views_.size()) - 1;
  }
  int mesh(const std::string& kind, const std::vector<std::pair<glm::vec3, glm::vec3>>& parts, int material, bool copy) {
    std::string key = kind;
    for (const auto& [s, o] : parts)
      key += std::to_string(s.x) + "," + std::to_string(s.y) + "," + std::to_string(s.z) +
             (kind == "boxes" ? "@" + std::to_string(o.x) + "," + std::to_string(o.y) + "," + std::to_string(o.z) : "");
    key += "/" + std::to_string(material);
    if (copy) key += "#" + std::to_string(meshes_.size());
    if (auto it = cache_.find(key); it != cache_.end()) return it->second;
    const glm::vec3 s = parts[0].first;
    std::vector<float> pos, nor, uv;
    std::vector<uint16_t> idx;
    auto quad = [&](glm::vec3 c, glm::vec3 u, glm::vec3 v) {  // corner c, edges u, v; normal u x v
      glm::vec3 n = glm::normalize(glm::cross(u, v));
      uint16_t b = uint16_t(pos.size() / 3);
      glm::vec3 q[4] = {c, c + u, c + u + v, c + v};
      glm::vec2 t[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int k = 0; k < 4; ++k) {
        pos.insert(pos.end(), {q[k].x, q[k].y, q[k].z});
        nor.insert(nor.end(), {n.x, n.y, n.z});
        uv.insert(uv.end(), {t[k].x, t[k].y});
      }
      idx.insert(idx.end(), {b, uint16_t(b + 1), uint16_t(b + 2), b, uint16_t(b + 2), uint16_t(b + 3)});
    };
    if (kind == "box" || kind == "boxes") {
      for (const auto& [s, o] : parts) {
        glm::vec3 h = 0.5f * s;
        quad(o + glm::vec3(-h.x, -h.y, h.z), {s.x, 0, 0}, {0, s.y, 0});   // +z
        quad(o + glm::vec3(h.x, -h.y, -h.z), {-s.x, 0, 0}, {0, s.y, 0});  // -z
        quad(o + glm::vec3(h.x, -h.y, h.z), {0, 0, -s.z}, {0, s.y, 0});   // +x
        quad(o + glm::vec3(-h.x, -h.y, -h.z), {0, 0, s.z}, {0, s.y, 0});  // -x
        quad(o + glm::vec3(-h.x, h.y, h.z), {s.x, 0, 0}, {0, 0, -s.z});   // +y
        quad(o + glm::vec3(-h.x, -h.y, -h.z), {s.x, 0, 0}, {0, 0, s.z});  // -y
      }
    } else {
      const int seg = 20;
      const float r = s.x, hgt = s.y;
      for (int i = 0; i < seg; ++i) {  // side quads
        float a0 = float(2 * M_PI * i / seg), a1 = float(2 * M_PI * (i + 1) / seg);
        glm::vec3 p0(r * std::cos(a0), 0, r * std::sin(a0)), p1(r * std::cos(a1), 0, r * std::sin(a1));
        uint16_t b = uint16_t(pos.size() / 3);
        glm::vec3 q[4] = {p0, p1, p1 + glm::vec3(0, hgt, 0), p0 + glm::vec3(0, hgt, 0)};
        float na[4] = {a0, a1, a1, a0};
        for (int k = 0; k < 4; ++k) {
          pos.insert(pos.end(), {q[k].x, q[k].y, q[k].z});
          nor.insert(nor.end(), {std::cos(na[k]), 0.0f, std::sin(na[k])});
          uv.insert(uv.end(), {float(i) / seg, k >= 2 ? 1.0f : 0.0f});
        }
        idx.insert(idx.end(), {b, uint16_t(b + 2), uint16_t(b + 1), b, uint16_t(b + 3), uint16_t(b + 2)});
      }
      for (int cap = 0; cap < 2; ++cap) {  // bottom and top disks
        float y = cap ? hgt : 0.0f, ny = cap ? 1.0f : -1.0f;
        uint16_t c = uint16_t(pos.size() / 3);
        pos.insert(pos.end(), {0.0f, y, 0.0f});
        nor.insert(nor.end(), {0.0f, ny, 0.0f});
        uv.insert(uv.end(), {0.5f, 0.5f});
        for (int i = 0; i <= seg; ++i) {
          float a = float(2 * M_PI * i / seg);
          pos.insert(pos.end(), {r * std::cos(a), y, r * std::sin(a)});
          nor.insert(nor.end(), {0.0f, ny, 0.0f});
          uv.insert(uv.end(), {0.5f + 0.5f * std::cos(a), 0.5f + 0.5f * std::sin(a)});
        }
        for (int i = 0; i < seg; ++i) {
          uint16_t a = uint16_t(c + 1 + i), b = uint16_t(c + 2 + i);
          if (cap) idx.insert(idx.end(), {c, b, a});
          else idx.insert(idx.end(), {c, a, b});
        }
      }
    }
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (size_t i = 0; i < pos.size(); i += 3) {
      lo = glm::min(lo, glm::vec3(pos[i], pos[i + 1], pos[i + 2]));
      hi = glm::max(hi, glm::vec3(pos[i], pos[i + 1], pos[i + 2]));
    }
    const size_t nv = pos.size() / 3;
    int vp = addView(pos.data(), pos.size() * 4, 34962), vn = addView(nor.data(), nor.size() * 4, 34962),
        vu = addView(uv.data(), uv.size() * 4, 34962), vi = addView(idx.data(), idx.size() * 2, 34963);
    int a0 = int(accessors_.size());
    accessors_.push_back({{"bufferView", vp},
                          {"componentType", 5126},
                          {"count", nv},
                          {"type", "VEC3"},
                          {"min", {lo.x, lo.y, lo.z}},
                          {"max", {hi.x, hi.y, hi.z}}});
    accessors_.push_back({{"bufferView", vn}, {"componentType", 5126}, {"count", nv}, {"type", "VEC3"}});
    accessors_.push_back({{"bufferView", vu}, {"componentType", 5126}, {"count", nv}, {"type", "VEC2"}});
    accessors_.push_back({{"bufferView", vi}, {"componentType", 5123}, {"count", idx.size()}, {"type", "SCALAR"}});
    meshes_.push_back({{"name", key},
                       {"primitives",
                        {{{"attributes", {{"POSITION", a0}, {"NORMAL", a0 + 1}, {"TEXCOORD_0", a0 + 2}}},
                          {"indices", a0 + 3},
                          {"material", material}}}}});
    cache_[key] = int(meshes_.size()) - 1;
    return cache_[key];
  }

  std::vector<uint8_t> data_;
  json nodes_ = json::array(), meshes_ = json::array(), materials_ = json::array(), accessors_ = json::array(), views_ = json::array();
  json buffers_ = json::array(), images_ = json::array(), textures_ = json::array();  // imported (buffer 0 is data_)
  std::vector<std::pair<std::string, std::string>> copies_;                           // imported files: source, relative target
  std::vector<int> isChild_;
  std::map<std::string, int> cache_;
};

// Room shell: floor and back wall (and a side wall), shared by the scenes.
void room(GltfBuilder& b, glm::vec3 floorColor, glm::vec3 wallColor) {
  b.node("floor", "floor", b.box({4.0f, 0.04f, 4.0f}, b.material("floor", floorColor)), {0, -0.02f, 0});
  b.node("wall", "wall", b.box({4.0f, 2.6f, 0.06f}, b.material("wall", wallColor)), {0, 1.3f, -2.03f});
}

// A table with four legs as parts (children): top surface at height h.
int table(GltfBuilder& b, const std::string& name, glm::vec3 at, glm::vec2 size, float h, int mat) {
  int t = b.node(name, "table", b.box({size.x, 0.05f, size.y}, mat), {at.x, h - 0.025f, at.z});
  int leg = b.box({0.06f, h - 0.05f, 0.06f}, mat);
  int k = 0;
  for (float sx : {-1.0f, 1.0f})
    for (float sz : {-1.0f, 1.0f}) {
      int l = b.node(name + "_leg" + std::to_string(++k), "table leg", leg,
                     {sx * (0.5f * size.x - 0.06f), -0.5f * (h - 0.05f) - 0.025f + 0.0f, sz * (0.5f * size.y - 0.06f)});
      b.child(t, l);
    }
  return t;
}

// A shelf against a wall (x along it): two side panels (parts) and boards at the given heights (board objects are parts
// of the shelf too, so objects can stand on a board).
int shelf(GltfBuilder& b, glm::vec3 at, const std::vector<float>& boards, int mat) {
  const float w = 1.0f, d = 0.32f, H = boards.back() + 0.3f;
  // Children are placed relative to the shelf node (the bottom board, centered at y = 0.015).
  int s = b.node("shelf", "shelf", b.box({w, 0.03f, d}, mat), {at.x, 0.015f, at.z});
  int side = b.box({0.03f, H, d}, mat);
  b.child(s, b.node("shelf_side1", "shelf side", side, {-0.5f * w - 0.015f, 0.5f * H - 0.015f, 0}));
  b.child(s, b.node("shelf_side2", "shelf side", side, {0.5f * w + 0.015f, 0.5f * H - 0.015f, 0}));
  int board = b.box({w, 0.03f, d}, mat);
  for (size_t i = 0; i < boards.size(); ++i)
    b.child(s, b.node("shelf_board" + std::to_string(i + 1), "shelf board", board, {0, boards[i] - 0.015f - 0.015f, 0}));
  return s;
}

// A closed room W x H x D centered on the origin: floor, ceiling, four walls and, through the right wall, a door
// frame with its door standing in the opening (1 cm into each jamb, 3 cm above the floor).
void closedRoom(GltfBuilder& b, float W, float H, float D, glm::vec3 floorColor, glm::vec3 ceilingColor, glm::vec3 wallColor,
                glm::vec3 doorColor) {
  b.node("floor", "floor", b.box({W, 0.04f, D}, b.material("floor", floorColor)), {0, -0.02f, 0});
  b.node("ceiling", "ceiling", b.box({W, 0.04f, D}, b.material("ceiling", ceilingColor)), {0, H + 0.02f, 0});
  const int wallMat = b.material("wall", wallColor);
  const int wallZ = b.box({W + 0.12f, H, 0.06f}, wallMat), wallX = b.box({0.06f, H, D}, wallMat);
  b.node("wall_back", "wall", wallZ, {0, 0.5f * H, -0.5f * D - 0.03f});
  b.node("wall_front", "wall", wallZ, {0, 0.5f * H, 0.5f * D + 0.03f});
  b.node("wall_left", "wall", wallX, {-0.5f * W - 0.03f, 0.5f * H, 0});
  b.node("wall_right", "wall", wallX, {0.5f * W + 0.03f, 0.5f * H, 0});
  const int frameMat = b.material("door frame", {0.95f, 0.95f, 0.95f});
  b.node(
      "door_frame", "door frame",
      b.boxes(
          {{{0.12f, 2.1f, 0.08f}, {0, 1.05f, -0.49f}}, {{0.12f, 2.1f, 0.08f}, {0, 1.05f, 0.49f}}, {{0.12f, 0.08f, 1.06f}, {0, 2.06f, 0}}},
          frameMat),
      {0.5f * W, 0, 1.0f});
  b.node("door", "door", b.box({0.04f, 1.97f, 0.92f}, b.material("door", doorColor)), {0.5f * W - 0.04f, 0.03f + 0.985f, 1.0f});
}

// A bookcase exported as one mesh (sides, bottom, top, back and two boards at 0.6 and 1.2 m) with its back against
// a wall: back = -1 puts the back panel toward -z (a back wall), +1 toward +z (a front wall).
void bookcase(GltfBuilder& b, glm::vec3 at, float back, glm::vec3 color) {
  const int mat = b.material("bookcase", color);
  b.node("bookcase", "bookshelf",
         b.boxes({{{0.03f, 1.8f, 0.32f}, {-0.385f, 0.9f, 0}},
                  {{0.03f, 1.8f, 0.32f}, {0.385f, 0.9f, 0}},
                  {{0.74f, 0.03f, 0.32f}, {0, 0.015f, 0}},
                  {{0.74f, 0.03f, 0.32f}, {0, 1.785f, 0}},
                  {{0.74f, 0.02f, 0.3f}, {0, 0.6f, -0.01f * back}},
                  {{0.74f, 0.02f, 0.3f}, {0, 1.2f, -0.01f * back}},
                  {{0.74f, 1.74f, 0.01f}, {0, 0.9f, 0.155f * back}}},
                 mat),
         at);
}
}  // namespace

namespace {
// The living room: two identical cups (table / shelf), two identical pictures (hanging / standing on the shelf)
std::string writeLivingRoom(const std::string& dir) {
  GltfBuilder b;
  room(b, {0.55f, 0.45f, 0.35f}, {0.85f, 0.85f, 0.8f});
  int wood = b.material("wood", {0.6f, 0.4f, 0.2f});
  table(b, "table", {0.6f, 0, 0.4f}, {1.2f, 0.7f}, 0.75f, wood);
  shelf(b, {-1.2f, 0, -1.82f}, {0.5f, 1.0f}, b.material("shelf", {0.35f, 0.25f, 0.2f}));
  int cup = b.cylinder(0.045f, 0.1f, b.material("cup", {0.9f, 0.9f, 0.95f}));
  b.node("cup1", "cup", cup, {0.45f, 0.75f, 0.35f});
  b.node("cup2", "cup", cup, {-1.35f, 1.0f, -1.82f});
  int frame = b.box({0.4f, 0.3f, 0.03f}, b.material("picture", {0.2f, 0.35f, 0.7f}));
  b.node("picture1", "picture", frame, {0.6f, 1.6f, -1.985f});
  b.node("picture2", "picture", frame, {-1.0f, 0.65f, -1.9f});
  b.node("book", "book", b.box({0.22f, 0.04f, 0.16f}, b.material("book", {0.7f, 0.15f, 0.15f})), {-1.3f, 0.52f, -1.8f});
  b.node("chair", "chair", b.box({0.45f, 0.9f, 0.45f}, b.material("chair", {0.25f, 0.3f, 0.25f})), {0.6f, 0.45f, 1.1f});
  b.node("lamp", "lamp", b.cylinder(0.08f, 0.4f, b.material("lamp", {0.95f, 0.85f, 0.3f})), {0.95f, 0.75f, 0.5f});
  b.node("rug", "rug", b.box({1.6f, 0.01f, 1.0f}, b.material("rug", {0.5f, 0.1f, 0.3f})), {0.6f, 0.005f, 0.5f});
  b.node("switch", "light switch", b.box({0.08f, 0.12f, 0.02f}, b.material("switch", {0.95f, 0.95f, 0.95f})), {1.6f, 1.2f, -1.99f}, 0,
         json::array({{{"predicate", "turns on"}, {"object", "lamp"}}}));
  const std::string path = dir + "/living_room.gltf";
  b.save(path);
  return path;
}

// The kitchen: two identical bowls (counter / inside the cabinet), fruit in a bowl, two identical mugs
std::string writeKitchen(const std::string& dir) {
  GltfBuilder b;
  room(b, {0.7f, 0.7f, 0.65f}, {0.75f, 0.8f, 0.85f});
  int counterMat = b.material("counter", {0.45f, 0.45f, 0.5f});
  b.node("counter", "counter", b.box({2.0f, 0.9f, 0.6f}, counterMat), {0.2f, 0.45f, -1.7f});
  int cab = b.node("cabinet", "cabinet", b.box({0.8f, 0.03f, 0.35f}, b.material("cabinet", {0.8f, 0.75f, 0.6f})), {-0.6f, 1.4f, -1.82f});
  int side = b.box({0.03f, 0.5f, 0.35f}, b.material("cabinet side", {0.8f, 0.75f, 0.6f}));
  b.child(cab, b.node("cabinet_side1", "cabinet side", side, {-0.415f, 0.235f, 0}));
  b.child(cab, b.node("cabinet_side2", "cabinet side", side, {0.415f, 0.235f, 0}));
  b.child(cab, b.node("cabinet_top", "cabinet top", b.box({0.8f, 0.03f, 0.35f}, b.material("cabinet top", {0.8f, 0.75f, 0.6f})),
                      {0, 0.485f, 0}));
  int bowl = b.cylinder(0.1f, 0.06f, b.material("bowl", {0.95f, 0.6f, 0.2f}));
  b.node("bowl1", "bowl", bowl, {0.5f, 0.9f, -1.65f});
  b.node("bowl2", "bowl", bowl, {-0.6f, 1.415f, -1.82f});
  b.node("apple", "apple", b.cylinder(0.035f, 0.06f, b.material("apple", {0.8f, 0.1f, 0.1f})), {0.5f, 0.915f, -1.65f});
  int mug = b.cylinder(0.04f, 0.09f, b.material("mug", {0.2f, 0.5f, 0.3f}));
  b.node("mug1", "mug", mug, {0.0f, 0.9f, -1.6f});
  b.node("mug2", "mug", mug, {1.4f, 0.75f, 0.6f});
  table(b, "table", {1.2f, 0, 0.6f}, {0.9f, 0.9f}, 0.75f, b.material("table", {0.55f, 0.35f, 0.2f}));
  b.node("kettle", "kettle", b.cylinder(0.08f, 0.2f, b.material("kettle", {0.7f, 0.7f, 0.75f})), {-0.2f, 0.9f, -1.7f});
  b.node("clock", "clock", b.box({0.3f, 0.3f, 0.03f}, b.material("clock", {0.9f, 0.9f, 0.9f})), {1.0f, 1.9f, -1.985f});
  b.node("stool", "stool", b.cylinder(0.18f, 0.6f, b.material("stool", {0.3f, 0.2f, 0.15f})), {0.6f, 0.0f, 0.9f});
  const std::string path = dir + "/kitchen.gltf";
  b.save(path);
  return path;
}

// The office: two identical plants (desk / floor), two identical frames (wall / desk), monitor and keyboard
std::string writeOffice(const std::string& dir) {
  GltfBuilder b;
  room(b, {0.4f, 0.4f, 0.45f}, {0.9f, 0.88f, 0.8f});
  table(b, "desk", {0.0f, 0, -1.4f}, {1.6f, 0.8f}, 0.74f, b.material("desk", {0.8f, 0.8f, 0.78f}));
  b.node("monitor", "monitor", b.box({0.6f, 0.38f, 0.05f}, b.material("monitor", {0.1f, 0.1f, 0.12f})), {0.0f, 0.93f, -1.6f});
  b.node("keyboard", "keyboard", b.box({0.45f, 0.02f, 0.15f}, b.material("keyboard", {0.3f, 0.3f, 0.3f})), {0.0f, 0.75f, -1.25f});
  int pot = b.cylinder(0.09f, 0.25f, b.material("plant", {0.2f, 0.6f, 0.25f}));
  b.node("plant1", "plant", pot, {0.6f, 0.74f, -1.5f});
  b.node("plant2", "plant", pot, {1.4f, 0.0f, -1.5f});
  int frame = b.box({0.3f, 0.22f, 0.02f}, b.material("frame", {0.8f, 0.55f, 0.2f}));
  b.node("frame1", "picture", frame, {-0.5f, 1.5f, -1.99f});
  b.node("frame2", "picture", frame, {-0.55f, 0.85f, -1.6f});
  b.node("chair", "chair", b.box({0.5f, 1.0f, 0.5f}, b.material("chair", {0.15f, 0.15f, 0.2f})), {0.0f, 0.5f, -0.5f});
  b.node("bin", "trash bin", b.cylinder(0.14f, 0.35f, b.material("bin", {0.3f, 0.3f, 0.35f})), {-1.0f, 0.0f, -1.4f});
  b.node("mouse", "mouse", b.box({0.06f, 0.03f, 0.1f}, b.material("mouse", {0.85f, 0.85f, 0.85f})), {0.35f, 0.755f, -1.25f});
  const std::string path = dir + "/office.gltf";
  b.save(path);
  return path;
}

// The lounge: a closed room as an export from a modelling tool writes it (issue #12's traits): door in a door frame
std::string writeLounge(const std::string& dir) {
  // and a window set into the walls, curtains around their rod, ceiling lights; identical objects as separate
  // meshes; a sofa and a stool sunk into the floor; lids and cup handles as top-level nodes; a bookcase as one
  // mesh (boards inside) beside a shelf whose boards are parts.
  GltfBuilder b;
  const float W = 5.0f, D = 4.0f, H = 2.6f;
  closedRoom(b, W, H, D, {0.55f, 0.42f, 0.3f}, {0.95f, 0.95f, 0.93f}, {0.82f, 0.8f, 0.72f}, {0.45f, 0.3f, 0.2f});
  // A window set 5 cm into the back wall, its rod (with the brackets that hold it to the wall) above it.
  const int windowMat = b.material("window", {0.9f, 0.9f, 0.88f});
  b.node("window", "window",
         b.boxes({{{1.0f, 0.06f, 0.1f}, {0, 0.57f, 0}},
                  {{1.0f, 0.06f, 0.1f}, {0, -0.57f, 0}},
                  {{0.06f, 1.2f, 0.1f}, {-0.47f, 0, 0}},
                  {{0.06f, 1.2f, 0.1f}, {0.47f, 0, 0}},
                  {{0.88f, 1.08f, 0.02f}, {0, 0, 0}}},
                 windowMat),
         {-1.0f, 1.5f, -0.5f * D});
  b.node("curtain_rod", "curtain rod",
         b.boxes({{{1.7f, 0.03f, 0.03f}, {0, 0, 0}}, {{0.02f, 0.03f, 0.1f}, {-0.8f, 0, -0.05f}}, {{0.02f, 0.03f, 0.1f}, {0.8f, 0, -0.05f}}},
                 b.material("curtain rod", {0.3f, 0.3f, 0.32f})),
         {-1.0f, 2.25f, -1.9f});
  const int curtainMat = b.material("curtain", {0.55f, 0.2f, 0.25f});
  b.node("curtain1", "curtain", b.box({0.45f, 1.65f, 0.04f}, curtainMat, true), {-1.62f, 2.27f - 0.825f, -1.9f});
  b.node("curtain2", "curtain", b.box({0.45f, 1.65f, 0.04f}, curtainMat, true), {-0.38f, 2.27f - 0.825f, -1.9f});
  const int lightMat = b.material("ceiling light", {1.0f, 0.97f, 0.85f});
  b.node("light1", "ceiling light", b.cylinder(0.2f, 0.08f, lightMat, true), {-0.9f, H - 0.08f, 0.3f});
  b.node("light2", "ceiling light", b.cylinder(0.2f, 0.08f, lightMat, true), {1.2f, H - 0.08f, -0.5f});
  // Seating: a sofa of one mesh sunk 1.5 cm into the floor, 40 cm from the coffee table on its rug.
  b.node("sofa", "sofa",
         b.boxes({{{2.0f, 0.42f, 0.9f}, {0, 0.21f, 0}},
                  {{2.0f, 0.45f, 0.2f}, {0, 0.645f, 0.35f}},
                  {{0.15f, 0.2f, 0.9f}, {-0.925f, 0.52f, 0}},
                  {{0.15f, 0.2f, 0.9f}, {0.925f, 0.52f, 0}}},
                 b.material("sofa", {0.3f, 0.4f, 0.55f})),
         {-0.9f, -0.015f, 1.25f});
  table(b, "coffee_table", {-0.9f, 0, 0.1f}, {1.0f, 0.6f}, 0.45f, b.material("coffee table", {0.5f, 0.33f, 0.2f}));
  b.node("rug", "rug", b.box({1.6f, 0.01f, 1.3f}, b.material("rug", {0.7f, 0.65f, 0.5f})), {-0.9f, 0.005f, 0.1f});
  // The tea set: lids and handles are nodes of their own, as exporters write them.
  const int porcelain = b.material("porcelain", {0.92f, 0.92f, 0.96f}), blue = b.material("teapot", {0.25f, 0.35f, 0.7f});
  b.node("teapot", "teapot", b.cylinder(0.07f, 0.12f, blue), {-1.15f, 0.45f, 0.1f});
  b.node("teapot_lid", "lid", b.cylinder(0.05f, 0.02f, blue), {-1.15f, 0.57f, 0.1f});
  b.node("sugar_bowl", "sugar bowl", b.cylinder(0.05f, 0.06f, porcelain), {-0.95f, 0.45f, 0.25f});
  b.node("sugar_bowl_lid", "lid", b.cylinder(0.045f, 0.015f, porcelain), {-0.95f, 0.51f, 0.25f});
  const int cupMat = b.material("cup", {0.95f, 0.85f, 0.6f});
  const glm::vec2 cups[2] = {{-0.75f, 0.0f}, {-0.55f, 0.2f}};
  for (int k = 0; k < 2; ++k) {
    const std::string n = std::to_string(k + 1);
    b.node("saucer" + n, "saucer", b.cylinder(0.07f, 0.012f, porcelain, true), {cups[k].x, 0.45f, cups[k].y});
    b.node("cup" + n, "cup", b.cylinder(0.04f, 0.07f, cupMat, true), {cups[k].x, 0.462f, cups[k].y});
    b.node("cup" + n + "_handle", "handle", b.box({0.02f, 0.045f, 0.012f}, cupMat, true), {cups[k].x + 0.048f, 0.5f, cups[k].y});
  }
  // A bookcase exported as one mesh (sides, bottom, top, back and two boards) against the back wall.
  bookcase(b, {1.6f, 0, -1.84f}, -1.0f, {0.4f, 0.28f, 0.18f});
  const int bookMat = b.material("book", {0.2f, 0.45f, 0.3f});
  b.node("book1", "book", b.box({0.2f, 0.04f, 0.15f}, bookMat, true), {1.5f, 0.63f, -1.84f});
  b.node("cup3", "cup", b.cylinder(0.04f, 0.07f, cupMat, true), {1.75f, 1.21f, -1.84f});
  // A shelf whose boards and sides are parts (child nodes), against the front wall.
  shelf(b, {1.2f, 0, 1.82f}, {0.45f, 0.9f}, b.material("shelf", {0.6f, 0.5f, 0.4f}));
  b.node("plant", "plant", b.cylinder(0.08f, 0.25f, b.material("plant", {0.25f, 0.55f, 0.25f})), {0.95f, 0.45f, 1.82f});
  b.node("book2", "book", b.box({0.2f, 0.04f, 0.15f}, bookMat, true), {1.4f, 0.92f, 1.82f});
  b.node("cabinet", "cabinet", b.box({1.0f, 0.8f, 0.45f}, b.material("cabinet", {0.75f, 0.7f, 0.6f})), {0.5f, 0.4f, -1.775f});
  b.node("lamp", "lamp", b.cylinder(0.1f, 0.45f, b.material("lamp", {0.95f, 0.85f, 0.4f})), {0.25f, 0.8f, -1.8f});
  b.node("stool", "stool", b.cylinder(0.18f, 0.45f, b.material("stool", {0.35f, 0.22f, 0.15f})), {0.1f, -0.02f, 0.25f});
  b.node("picture", "picture", b.box({0.03f, 0.5f, 0.7f}, b.material("picture", {0.2f, 0.5f, 0.65f})), {-0.5f * W + 0.015f, 1.5f, 1.2f});
  b.node("switch", "light switch", b.box({0.02f, 0.12f, 0.08f}, b.material("switch", {0.97f, 0.97f, 0.97f})),
         {0.5f * W - 0.01f, 1.2f, 0.3f}, 0,
         json::array({{{"predicate", "turns on"}, {"object", "light1"}}, {{"predicate", "turns on"}, {"object", "light2"}}}));
  const std::string path = dir + "/lounge.gltf";
  b.save(path);
  return path;
}

// The studio (issue #33): a closed room furnished with real third-party models (Khronos glTF sample assets, CC0 /
// CC-BY, read from modelsDir = ../shared/data/gltf, copied beside the written file and never into assets/) among the
// project's own boxes: a sofa and a cabinet against walls, a floor lamp that floats 1.1 cm as its file has it,
// curtains on a rod beside a window set in the wall, lidded and handled tableware and clutter on a coffee table, a
// cabinet and a bookcase's boards. Its relationships are reviewed by hand in tests/fixtures/studio.relationships.json.
std::string writeStudioScene(const std::string& dir, const std::string& modelsDir) {
  GltfBuilder b;
  auto model = [&](const std::string& name) {
    const std::string p = modelsDir + "/" + name + "/glTF/" + name + ".gltf";
    if (!std::filesystem::exists(p)) throw std::runtime_error(p + ": no such model (the studio reads the Khronos sample models)");
    return b.import(p, "studio_models/" + name);
  };
  const float W = 5.0f, D = 4.0f, H = 2.6f;
  closedRoom(b, W, H, D, {0.6f, 0.5f, 0.38f}, {0.95f, 0.95f, 0.94f}, {0.78f, 0.82f, 0.8f}, {0.5f, 0.35f, 0.22f});
  b.node("switch", "light switch", b.box({0.02f, 0.12f, 0.08f}, b.material("switch", {0.97f, 0.97f, 0.97f})),
         {0.5f * W - 0.01f, 1.2f, 0.3f}, 0, json::array({{{"predicate", "turns on"}, {"object", "light"}}}));
  b.node("light", "ceiling light", b.cylinder(0.22f, 0.08f, b.material("ceiling light", {1.0f, 0.97f, 0.85f})), {0.0f, H - 0.08f, 0.0f});
  // The window (a real model, 4 cm deep) set 2 cm into the back wall; the rod's brackets reach the wall; the
  // curtains hang from the rod on both sides of the window.
  const auto window = model("GlassBrokenWindow");
  b.place(window, {"WindowFrame", "WindowsGlass", "WindowClasp"}, "window", "window", {-0.9f, 1.1f, -0.5f * D});
  b.node("curtain_rod", "curtain rod",
         b.boxes(
             {{{1.3f, 0.03f, 0.03f}, {0, 0, 0}}, {{0.02f, 0.03f, 0.07f}, {-0.6f, 0, -0.035f}}, {{0.02f, 0.03f, 0.07f}, {0.6f, 0, -0.035f}}},
             b.material("curtain rod", {0.3f, 0.3f, 0.32f})),
         {-0.9f, 1.8f, -0.5f * D + 0.07f});
  const int curtainMat = b.material("curtain", {0.3f, 0.45f, 0.6f});
  b.node("curtain1", "curtain", b.box({0.35f, 1.1f, 0.03f}, curtainMat, true), {-1.35f, 1.82f - 0.55f, -0.5f * D + 0.07f});
  b.node("curtain2", "curtain", b.box({0.35f, 1.1f, 0.03f}, curtainMat, true), {-0.45f, 1.82f - 0.55f, -0.5f * D + 0.07f});
  // The sofa with its back against the left wall; the coffee table in front of it on a rug; an armchair across.
  b.place(model("GlamVelvetSofa"), {"GlamVelvetSofa_legs", "GlamVelvetSofa_fabric", "GlamVelvetSofa_feet"}, "sofa", "sofa",
          {-0.5f * W + 0.628f, 0, 0}, 90);
  table(b, "coffee_table", {-0.95f, 0, 0}, {0.7f, 1.2f}, 0.45f, b.material("coffee table", {0.45f, 0.3f, 0.2f}));
  b.node("rug", "rug", b.box({1.3f, 0.01f, 1.8f}, b.material("rug", {0.75f, 0.68f, 0.52f})), {-0.8f, 0.005f, 0});
  b.place(model("SheenChair"), {"SheenChair_fabric", "SheenChair_wood", "SheenChair_metal", "SheenChair_label"}, "armchair", "chair",
          {0.15f, 0, 0}, -90);
  b.place(model("LightsPunctualLamp"), {"#0", "#1", "#2"}, "floor_lamp", "lamp", {-2.0f, 0, 1.55f});
  // On the coffee table: the covered dish's bowl with its olives (the cover's file pose is mid-animation: left
  // out), a teapot with its lid, a cup with its handle on a saucer, an avocado.
  const auto dish = model("IridescentDishWithOlives");
  b.place(dish, {"glassDish", "goldLeaf"}, "dish", "dish", {-0.95f, 0.45f, -0.3f});
  b.place(dish, {"olives"}, "olives", "olives", {-0.95f, 0.45f, -0.3f});
  const int porcelain = b.material("porcelain", {0.93f, 0.93f, 0.96f}), red = b.material("teapot", {0.7f, 0.25f, 0.2f});
  b.node("teapot", "teapot", b.cylinder(0.07f, 0.12f, red), {-1.1f, 0.45f, 0.3f});
  b.node("teapot_lid", "lid", b.cylinder(0.05f, 0.02f, red), {-1.1f, 0.57f, 0.3f});
  b.node("saucer", "saucer", b.cylinder(0.07f, 0.012f, porcelain), {-0.8f, 0.45f, 0.35f});
  const int cupMat = b.material("cup", {0.95f, 0.85f, 0.6f});
  b.node("cup", "cup", b.cylinder(0.04f, 0.07f, cupMat), {-0.8f, 0.462f, 0.35f});
  b.node("cup_handle", "handle", b.box({0.02f, 0.045f, 0.012f}, cupMat), {-0.8f + 0.048f, 0.5f, 0.35f});
  b.place(model("Avocado"), {"Avocado"}, "avocado", "avocado", {-0.75f, 0.45f, -0.03f});
  // A cabinet against the back wall with a table lamp, a vase of flowers and a candle holder on it.
  b.node("cabinet", "cabinet", b.box({1.4f, 0.8f, 0.45f}, b.material("cabinet", {0.8f, 0.75f, 0.65f})), {1.0f, 0.4f, -0.5f * D + 0.225f});
  b.place(model("IridescenceLamp"), {"lamp", "lamp_transmission", "lamp_iridescence"}, "table_lamp", "lamp", {0.55f, 0.8f, -1.775f});
  b.place(model("GlassVaseFlowers"), {"GlassAlpha", "Flowers1"}, "vase", "vase", {1.32f, 0.8f, -1.775f});
  b.place(model("GlassHurricaneCandleHolder"), {"GlassHurricaneCandleHolder-opaque", "GlassHurricaneCandleHolder-glass"}, "candle_holder",
          "candle holder", {1.1f, 0.8f, -1.8f});
  // A bookcase of one mesh against the front wall (boards inside), books and a water bottle on its boards.
  bookcase(b, {1.3f, 0, 0.5f * D - 0.16f}, 1.0f, {0.42f, 0.3f, 0.2f});
  const int bookMat = b.material("book", {0.55f, 0.2f, 0.25f});
  b.node("book1", "book", b.box({0.2f, 0.04f, 0.15f}, bookMat, true), {1.15f, 0.63f, 1.84f});
  b.node("book2", "book", b.box({0.2f, 0.04f, 0.15f}, bookMat, true), {1.42f, 0.63f, 1.84f});
  b.place(model("WaterBottle"), {"WaterBottle"}, "bottle", "bottle", {1.3f, 1.21f + 0.13f, 1.84f});
  b.place(model("MaterialsVariantsShoe"), {"Shoe"}, "shoe", "shoe", {1.9f, 0.001f, -0.3f}, 30);
  b.node("picture", "picture", b.box({0.03f, 0.5f, 0.8f}, b.material("picture", {0.25f, 0.45f, 0.3f})), {-0.5f * W + 0.015f, 1.5f, 0});
  const std::string path = dir + "/studio.gltf";
  b.save(path);
  return path;
}

}  // namespace

std::vector<std::string> writeAuthoredScenes(const std::string& dir) {
  std::filesystem::create_directories(dir);
  return {writeLivingRoom(dir), writeKitchen(dir), writeOffice(dir), writeLounge(dir)};
}

std::string writeStudio(const std::string& dir, const std::string& modelsDir) {
  std::filesystem::create_directories(dir);
  return writeStudioScene(dir, modelsDir);
}

}  // namespace splatrel
