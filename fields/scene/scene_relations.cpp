#include "fields/scene/scene_relations.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

namespace splatrel {

const std::vector<std::string>& geometricPredicates() {
  static const std::vector<std::string> p = {"none", "standing on", "lying on", "hanging on", "attached to", "part of",
                                             "same as", "bigger than", "smaller than", "higher than", "lower than",
                                             "close by", "inside", "standing in"};
  return p;
}

namespace {
struct Box {
  glm::vec3 lo, hi;
  glm::vec3 size() const { return hi - lo; }
  float volume() const { glm::vec3 s = glm::max(size(), glm::vec3(1e-4f)); return s.x * s.y * s.z; }
};

float overlap1(float a0, float a1, float b0, float b1) { return std::max(0.0f, std::min(a1, b1) - std::max(a0, b0)); }

float gap(const Box& a, const Box& b) {
  glm::vec3 d = glm::max(glm::vec3(0.0f), glm::max(a.lo - b.hi, b.lo - a.hi));
  return glm::length(d);
}

bool structural(const std::string& cls) { return cls == "floor" || cls == "wall" || cls == "ceiling"; }

// An object's own geometry up to a rigid motion: vertex and triangle counts, the sorted squared distances of its
// distinct vertices to their centroid and its sorted triangle areas. Exporters write identical objects (two cups)
// as separate meshes with the same vertices, so mesh indices alone miss them.
struct GeometrySignature {
  size_t vertices = 0, triangles = 0;
  std::vector<float> radii, areas;
  float scale = 0;  // the largest radius: tolerances are relative to it
  bool same(const GeometrySignature& o) const {
    if (vertices == 0 || vertices != o.vertices || triangles != o.triangles) return false;
    const float s = std::max(scale, o.scale), tol = 1e-3f * s * s;  // both lists are in squared lengths
    for (size_t k = 0; k < radii.size(); ++k)
      if (std::abs(radii[k] - o.radii[k]) > tol) return false;
    for (size_t k = 0; k < areas.size(); ++k)
      if (std::abs(areas[k] - o.areas[k]) > tol) return false;
    return true;
  }
};

std::vector<GeometrySignature> signatures(const SceneMesh& s) {
  std::vector<GeometrySignature> out(s.objects.size());
  std::vector<std::vector<uint32_t>> verts(s.objects.size());
  for (size_t t = 0; t < s.triangles.size(); ++t) {
    const uint32_t id = s.triangleObject[t];
    if (id == 0 || id > s.objects.size()) continue;
    const glm::vec3 a = s.positions[s.triangles[t].x], b = s.positions[s.triangles[t].y], c = s.positions[s.triangles[t].z];
    out[id - 1].areas.push_back(0.5f * glm::length(glm::cross(b - a, c - a)));
    out[id - 1].triangles++;
    for (int k = 0; k < 3; ++k) verts[id - 1].push_back(s.triangles[t][k]);
  }
  for (size_t i = 0; i < out.size(); ++i) {
    // Distinct positions (an exporter may split vertices by normal or uv).
    std::vector<glm::vec3> p;
    for (uint32_t v : verts[i]) p.push_back(s.positions[v]);
    std::sort(p.begin(), p.end(), [](const glm::vec3& a, const glm::vec3& b) { return a.x != b.x ? a.x < b.x : a.y != b.y ? a.y < b.y : a.z < b.z; });
    p.erase(std::unique(p.begin(), p.end()), p.end());
    glm::dvec3 c(0.0);
    for (const auto& x : p) c += glm::dvec3(x);
    if (!p.empty()) c /= double(p.size());
    for (const auto& x : p) out[i].radii.push_back(float(glm::dot(glm::dvec3(x) - c, glm::dvec3(x) - c)));
    std::sort(out[i].radii.begin(), out[i].radii.end());
    std::sort(out[i].areas.begin(), out[i].areas.end());
    out[i].vertices = p.size();
    out[i].scale = out[i].radii.empty() ? 0.0f : std::sqrt(out[i].radii.back());
  }
  return out;
}
}  // namespace

std::vector<Relation> deriveRelations(const SceneMesh& s, const RelationRules& r) {
  const size_t n = s.objects.size();
  std::vector<Box> box(n), full(n);
  for (size_t i = 0; i < n; ++i) box[i] = full[i] = {s.objects[i].bboxMin, s.objects[i].bboxMax};
  auto ancestorOf = [&](int a, int d) {  // is object a an ancestor of object d (ids)?
    for (int p = s.objects[d - 1].parent; p; p = s.objects[p - 1].parent)
      if (p == a) return true;
    return false;
  };
  for (size_t i = 0; i < n; ++i)  // extent of an object with its parts
    for (int p = s.objects[i].parent; p; p = s.objects[p - 1].parent) {
      full[p - 1].lo = glm::min(full[p - 1].lo, box[i].lo);
      full[p - 1].hi = glm::max(full[p - 1].hi, box[i].hi);
    }
  std::set<std::tuple<int, int, std::string>> out;
  std::set<std::pair<int, int>> related;  // pairs already in a contact/hierarchy relation
  auto add = [&](int a, int b, const std::string& p) {
    out.insert({a, b, p});
    related.insert({a, b});
    related.insert({b, a});
  };
  for (size_t i = 0; i < n; ++i) {
    const SceneObject& A = s.objects[i];
    if (A.parent) add(A.id, A.parent, "part of");
  }
  std::vector<int> support(n, 0);
  // Support and contact are relations of whole objects (roots, with their parts); parts only hold things up.
  for (size_t i = 0; i < n; ++i) {
    const SceneObject& A = s.objects[i];
    if (A.parent) continue;
    const Box& a = full[i];
    const float footprint = std::max(1e-6f, a.size().x * a.size().z);
    // Support: the highest top near A's bottom whose footprint holds most of A's. Near: within `contact` above it,
    // or below it by up to a quarter of A's height (models sunk into the floor by an export or a careless placement
    // still stand on it).
    float bestTop = -1e30f;
    const float sink = std::max(r.contact, r.sinkShare * a.size().y);
    for (size_t j = 0; j < n; ++j) {
      if (i == j || ancestorOf(A.id, s.objects[j].id) || ancestorOf(s.objects[j].id, A.id)) continue;
      const Box& b = box[j];
      // Sunk only into what nothing stands in (floors, or a box A's footprint overhangs): an apple whose bottom is
      // inside its bowl stands in it.
      const bool over = a.lo.x >= b.lo.x - r.contact && a.hi.x <= b.hi.x + r.contact && a.lo.z >= b.lo.z - r.contact && a.hi.z <= b.hi.z + r.contact;
      const float below = structural(s.objects[j].className) || !over ? sink : r.contact;
      if (a.lo.y > b.hi.y + r.contact || a.lo.y < b.hi.y - below || a.hi.y <= b.hi.y) continue;  // A rises above B
      float ov = overlap1(a.lo.x, a.hi.x, b.lo.x, b.hi.x) * overlap1(a.lo.z, a.hi.z, b.lo.z, b.hi.z);
      if (ov < r.footprintOverlap * footprint) continue;
      if (b.hi.y > bestTop) { bestTop = b.hi.y; support[i] = s.objects[j].id; }
    }
    if (support[i]) {
      float flat = a.size().y / std::max(a.size().x, a.size().z);
      add(A.id, support[i], flat < r.flatRatio ? "lying on" : "standing on");
      if (full[support[i] - 1].volume() >= r.sizeRatio * a.volume()) {
        add(support[i], A.id, "bigger than");
        add(A.id, support[i], "smaller than");
      }
      continue;
    }
    // Standing in: the bottom inside another object's box, the footprint within it (fruit in a bowl).
    for (size_t j = 0; j < n && !support[i]; ++j) {
      const Box& b = box[j];
      if (i == j || structural(s.objects[j].className) || ancestorOf(A.id, s.objects[j].id)) continue;
      bool within = a.lo.x >= b.lo.x - r.contact && a.hi.x <= b.hi.x + r.contact && a.lo.z >= b.lo.z - r.contact &&
                    a.hi.z <= b.hi.z + r.contact;
      if (within && a.lo.y >= b.lo.y - r.contact && a.lo.y < b.hi.y - r.contact) {
        add(A.id, s.objects[j].id, "standing in");
        support[i] = s.objects[j].id;
      }
    }
    if (support[i]) continue;
    // Vertical contact without support: hanging on / attached to (pictures, clocks, switches on walls).
    for (size_t j = 0; j < n; ++j) {
      if (i == j || ancestorOf(A.id, s.objects[j].id) || ancestorOf(s.objects[j].id, A.id)) continue;
      const Box& b = box[j];
      bool touchX = std::abs(a.lo.x - b.hi.x) <= r.contact || std::abs(b.lo.x - a.hi.x) <= r.contact;
      bool touchZ = std::abs(a.lo.z - b.hi.z) <= r.contact || std::abs(b.lo.z - a.hi.z) <= r.contact;
      float oy = overlap1(a.lo.y, a.hi.y, b.lo.y, b.hi.y);
      bool side = (touchX && overlap1(a.lo.z, a.hi.z, b.lo.z, b.hi.z) > 0 && oy > 0) ||
                  (touchZ && overlap1(a.lo.x, a.hi.x, b.lo.x, b.hi.x) > 0 && oy > 0);
      if (!side || oy < 0.9f * a.size().y) continue;
      add(A.id, s.objects[j].id, a.size().y >= r.hangingMinHeight ? "hanging on" : "attached to");
    }
  }
  // Inside: contained in a container's full extent (it has parts), not one of its parts, and not standing on one
  // of its parts (shelf boards hold things on, not in).
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) {
      if (i == j || s.objects[i].parent || structural(s.objects[j].className) || s.objects[j].parent) continue;
      if (support[i] && ancestorOf(s.objects[j].id, support[i])) continue;
      const Box& a = full[i];
      const Box& b = full[j];
      bool contained = glm::all(glm::greaterThanEqual(a.lo, b.lo - r.contact)) && glm::all(glm::lessThanEqual(a.hi, b.hi + r.contact));
      if (contained && b.volume() > r.sizeRatio * a.volume() && full[j].volume() > box[j].volume() * 1.5f)
        add(s.objects[i].id, s.objects[j].id, "inside");
    }
  // Same as: objects of the same class with the same mesh, or the same geometry up to a rigid motion.
  const std::vector<GeometrySignature> sig = signatures(s);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) {
      if (i == j || s.objects[i].className != s.objects[j].className) continue;
      if ((s.objects[i].mesh >= 0 && s.objects[i].mesh == s.objects[j].mesh) || sig[i].same(sig[j]))
        out.insert({s.objects[i].id, s.objects[j].id, "same as"});
    }
  // Close by, higher / lower than: nearby movable objects without a contact or hierarchy relation.
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) {
      const SceneObject &A = s.objects[i], &B = s.objects[j];
      if (i == j || structural(A.className) || structural(B.className) || related.count({A.id, B.id})) continue;
      if (ancestorOf(A.id, B.id) || ancestorOf(B.id, A.id) || (A.parent && A.parent == B.parent)) continue;
      if (A.parent || B.parent || gap(full[i], full[j]) >= r.closeBy) continue;
      out.insert({A.id, B.id, "close by"});
      if (full[i].lo.y >= full[j].hi.y - r.contact) {
        out.insert({A.id, B.id, "higher than"});
        out.insert({B.id, A.id, "lower than"});
      }
    }
  // Authored relationships (affordances geometry cannot see): extras.relationships [{predicate, object: name}].
  std::map<std::string, int> byName;
  for (const auto& o : s.objects) byName[o.name] = o.id;
  for (const auto& o : s.objects) {
    if (!o.extras.is_object() || !o.extras.contains("relationships")) continue;
    for (const auto& e : o.extras["relationships"]) {
      if (!e.is_object() || !e.contains("predicate") || !e.contains("object")) continue;
      auto it = byName.find(e["object"].get<std::string>());
      if (it != byName.end()) out.insert({o.id, it->second, e["predicate"].get<std::string>()});
    }
  }
  std::vector<Relation> rel;
  for (const auto& [a, b, p] : out) rel.push_back({a, b, p});
  return rel;
}

}  // namespace splatrel
