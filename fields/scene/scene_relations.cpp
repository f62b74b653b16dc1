#include "fields/scene/scene_relations.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <tuple>

namespace splatrel {

const std::vector<std::string>& geometricPredicates() {
  static const std::vector<std::string> p = {"none",       "standing on", "lying on",    "hanging on",   "attached to",
                                             "part of",    "same as",     "bigger than", "smaller than", "higher than",
                                             "lower than", "close by",    "inside",      "standing in"};
  return p;
}

namespace {
struct Box {
  glm::vec3 lo, hi;
  glm::vec3 size() const { return hi - lo; }
  float volume() const {
    glm::vec3 s = glm::max(size(), glm::vec3(1e-4f));
    return s.x * s.y * s.z;
  }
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
    // Distinct positions (an exporter may split vertices by normal or uv), on a 10 um grid from the object's corner:
    // the world transform rounds copies differently, so a seam's two vertices may coincide in one copy only.
    glm::vec3 lo(1e30f);
    for (uint32_t v : verts[i]) lo = glm::min(lo, s.positions[v]);
    std::vector<std::pair<std::array<long long, 3>, glm::vec3>> q;
    for (uint32_t v : verts[i]) {
      const glm::vec3 d = (s.positions[v] - lo) / 1e-5f;
      q.push_back({{std::llround(d.x), std::llround(d.y), std::llround(d.z)}, s.positions[v]});
    }
    std::sort(q.begin(), q.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    q.erase(std::unique(q.begin(), q.end(), [](const auto& a, const auto& b) { return a.first == b.first; }), q.end());
    std::vector<glm::vec3> p;
    for (const auto& e : q) p.push_back(e.second);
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

namespace {
// Upward-facing triangles of each object (normal y >= 0.7 by winding): the surfaces things rest on. An object without
// triangles (a scene given by boxes only) rests things on its box top.
struct Surfaces {
  std::vector<std::vector<std::array<glm::vec3, 3>>> up, all;  // per object index
};
Surfaces surfaces(const SceneMesh& s) {
  Surfaces out;
  out.up.resize(s.objects.size());
  out.all.resize(s.objects.size());
  for (size_t t = 0; t < s.triangles.size() && t < s.triangleObject.size(); ++t) {
    const uint32_t id = s.triangleObject[t];
    if (id == 0 || id > s.objects.size()) continue;
    const std::array<glm::vec3, 3> v = {s.positions[s.triangles[t].x], s.positions[s.triangles[t].y], s.positions[s.triangles[t].z]};
    const glm::vec3 n = glm::cross(v[1] - v[0], v[2] - v[0]);
    const float len = glm::length(n);
    if (len <= 0) continue;
    out.all[id - 1].push_back(v);
    if (n.y / len >= 0.7f) out.up[id - 1].push_back(v);
  }
  return out;
}

// Height of a triangle above the point (x, z), if the point lies in its vertical projection.
bool heightAt(const std::array<glm::vec3, 3>& t, float x, float z, float& y) {
  const float d = (t[1].z - t[2].z) * (t[0].x - t[2].x) + (t[2].x - t[1].x) * (t[0].z - t[2].z);
  if (std::abs(d) < 1e-12f) return false;
  const float a = ((t[1].z - t[2].z) * (x - t[2].x) + (t[2].x - t[1].x) * (z - t[2].z)) / d;
  const float b = ((t[2].z - t[0].z) * (x - t[2].x) + (t[0].x - t[2].x) * (z - t[2].z)) / d;
  const float c = 1 - a - b;
  if (a < -1e-5f || b < -1e-5f || c < -1e-5f) return false;
  y = a * t[0].y + b * t[1].y + c * t[2].y;
  return true;
}

// Over a 5x5 grid on the footprint of box a: the share of points where one of `tris` (or box b's top when there are
// none) lies at a height in [lo, hi], and the highest such height. With `any`, every height above lo counts.
struct Cover {
  float share = 0, top = -1e30f;
};
Cover coverUnder(const Box& a, const Box& b, const std::vector<std::array<glm::vec3, 3>>& tris, float lo, float hi) {
  Cover c;
  const int k = 5;
  int hit = 0;
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const float x = a.lo.x + (i + 0.5f) / k * (a.hi.x - a.lo.x), z = a.lo.z + (j + 0.5f) / k * (a.hi.z - a.lo.z);
      float best = -1e30f;
      if (tris.empty()) {
        if (x >= b.lo.x && x <= b.hi.x && z >= b.lo.z && z <= b.hi.z && b.hi.y >= lo && b.hi.y <= hi) best = b.hi.y;
      } else {
        for (const auto& t : tris) {
          float y;
          if (heightAt(t, x, z, y) && y >= lo && y <= hi) best = std::max(best, y);
        }
      }
      if (best > -1e30f) {
        ++hit;
        c.top = std::max(c.top, best);
      }
    }
  c.share = float(hit) / (k * k);
  return c;
}

float overlapDepth(const Box& a, const Box& b) {  // how far two boxes interpenetrate (0 when apart or touching)
  return std::min(
      {overlap1(a.lo.x, a.hi.x, b.lo.x, b.hi.x), overlap1(a.lo.y, a.hi.y, b.lo.y, b.hi.y), overlap1(a.lo.z, a.hi.z, b.lo.z, b.hi.z)});
}
float largest(const Box& b) { return std::max({b.size().x, b.size().y, b.size().z}); }
float footprintArea(const Box& b) { return std::max(1e-8f, b.size().x * b.size().z); }
bool within(const Box& a, const Box& b, float tol) {  // a's footprint inside b's
  return a.lo.x >= b.lo.x - tol && a.hi.x <= b.hi.x + tol && a.lo.z >= b.lo.z - tol && a.hi.z <= b.hi.z + tol;
}
}  // namespace

namespace {
// One derivation: the scene's boxes, parts and supports, and the relations found so far; each rule family is a step.
struct Derivation {
  const SceneMesh& s;
  const RelationRules& r;
  const size_t n;
  const Surfaces surf;
  std::vector<Box> box, full;  // own box; with the parts
  std::vector<int> parent;     // the node hierarchy, then parts an exporter wrote as nodes of their own
  std::vector<int> support, surfaceSupport;
  std::set<std::tuple<int, int, std::string>> out;
  std::set<std::pair<int, int>> related;     // pairs already in a contact/hierarchy relation (both orders)
  std::set<std::pair<size_t, size_t>> near;  // close-by pairs (indices)

  Derivation(const SceneMesh& scene, const RelationRules& rules)
      : s(scene), r(rules), n(scene.objects.size()), surf(surfaces(scene)), box(n), parent(n), support(n, 0), surfaceSupport(n, 0) {
    for (size_t i = 0; i < n; ++i) box[i] = {s.objects[i].bboxMin, s.objects[i].bboxMax}, parent[i] = s.objects[i].parent;
    extents();
  }
  bool ancestorOf(int a, int d) const {  // is object a an ancestor of object d (ids)?
    for (int p = parent[size_t(d - 1)]; p; p = parent[size_t(p - 1)])
      if (p == a) return true;
    return false;
  }
  int rootOf(int id) const {
    while (parent[size_t(id - 1)]) id = parent[size_t(id - 1)];
    return id;
  }
  void extents() {  // each object's extent with its parts
    full = box;
    for (size_t i = 0; i < n; ++i)
      for (int p = parent[i]; p; p = parent[size_t(p - 1)]) {
        full[size_t(p - 1)].lo = glm::min(full[size_t(p - 1)].lo, box[i].lo);
        full[size_t(p - 1)].hi = glm::max(full[size_t(p - 1)].hi, box[i].hi);
      }
  }
  bool hasParts(size_t i) const {
    for (size_t j = 0; j < n; ++j)
      if (parent[j] == s.objects[i].id) return true;
    return false;
  }
  bool isStructural(size_t i) const { return structural(s.objects[i].className); }
  bool movable(size_t i) const { return !parent[i] && !isStructural(i); }
  void add(int a, int b, const std::string& p) {
    out.insert({a, b, p});
    related.insert({a, b});
    related.insert({b, a});
  }

  // The support of root A (index i): the highest surface near its bottom under at least half its footprint; near =
  // within `contact` (or 1% of A's height: an export's float) above it, or below it by up to a quarter of A's height
  // (models sunk into the floor) when the surface is a floor, wall or ceiling, or a box A's footprint lies within (an
  // apple sunk into its bowl stands in it).
  int supportOf(size_t i) const {
    const Box& a = full[i];
    const float sink = std::max(r.contact, r.sinkShare * a.size().y), hover = std::max(r.contact, r.hoverShare * a.size().y);
    int best = 0;
    float bestTop = -1e30f;
    for (size_t j = 0; j < n; ++j) {
      if (i == j || ancestorOf(s.objects[i].id, s.objects[j].id) || ancestorOf(s.objects[j].id, s.objects[i].id)) continue;
      const Box& b = box[j];
      const float sunk = isStructural(j) || !within(a, b, r.contact) ? sink : r.contact;  // how far A may sit below
      if (b.hi.y < a.lo.y - hover || b.lo.y > a.lo.y + sunk) continue;
      if (overlap1(a.lo.x, a.hi.x, b.lo.x, b.hi.x) <= 0 || overlap1(a.lo.z, a.hi.z, b.lo.z, b.hi.z) <= 0) continue;
      const Cover c = coverUnder(a, b, surf.up[j], a.lo.y - hover, a.lo.y + sunk);
      if (c.share < r.footprintOverlap) continue;
      if (c.top > bestTop) {
        bestTop = c.top;
        best = s.objects[j].id;
      }
    }
    return best;
  }

  // Parts written as top-level nodes: a lid rests on its container and covers most of its top (footprint at least 40%
  // of the container's, within it, at most half its height); a handle hangs on the side of a much bigger object
  // (at most 15% of its volume and half its extent, touching or in it, sticking out of its footprint, within its
  // height) with nothing under it (a curtain rod beside a floor lamp's box is no handle).
  void parts() {
    for (size_t i = 0; i < n; ++i) {
      if (parent[i] || hasParts(i) || isStructural(i)) continue;
      const Box& a = box[i];
      const int sup = supportOf(i);
      for (size_t j = 0; j < n && !parent[i]; ++j) {
        if (i == j || parent[j] || isStructural(j) || full[j].volume() <= a.volume()) continue;
        const Box& b = full[j];
        const bool lid = sup == s.objects[j].id && within(a, b, r.contact) && footprintArea(a) >= r.lidShare * footprintArea(b) &&
                         a.size().y <= 0.5f * b.size().y;
        const bool handle = !sup && gap(a, b) <= r.contact && !within(a, b, r.contact) && a.volume() <= r.partShare * b.volume() &&
                            a.lo.y >= b.lo.y - r.contact && a.hi.y <= b.hi.y + r.contact && largest(a) <= 0.5f * glm::length(b.size());
        if (lid || handle) parent[i] = s.objects[j].id;
      }
    }
    extents();
    for (size_t i = 0; i < n; ++i)
      if (parent[i]) add(s.objects[i].id, parent[i], "part of");
  }

  // Floors, walls and ceilings: what is held is attached to what holds it: a wall to the floor it meets, the ceiling
  // to the walls it meets.
  void structure() {
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j)
        if (s.objects[i].className == "wall" && gap(box[i], box[j]) <= r.contact) {
          if (s.objects[j].className == "floor") add(s.objects[i].id, s.objects[j].id, "attached to");
          if (s.objects[j].className == "ceiling") add(s.objects[j].id, s.objects[i].id, "attached to");
        }
  }

  // Support and contact are relations of whole objects (roots, with their parts); parts only hold things up.
  void contacts() {
    for (size_t i = 0; i < n; ++i)
      if (movable(i)) surfaceSupport[i] = supportOf(i);
    for (size_t i = 0; i < n; ++i) {
      if (!movable(i)) continue;
      const SceneObject& A = s.objects[i];
      const Box& a = full[i];
      // Set into a floor, wall or ceiling other than the support (door frames and windows in walls): attached to it;
      // a door frame still stands on the floor (support wins over attachment).
      bool builtIn = false;
      const int sup = surfaceSupport[i];
      for (size_t j = 0; j < n; ++j)
        if (isStructural(j) && s.objects[j].id != sup && overlapDepth(a, box[j]) > r.contact) {
          add(A.id, s.objects[j].id, "attached to");
          builtIn = true;
        }
      if (sup) {
        support[i] = sup;
        const size_t si = size_t(sup - 1);
        // Standing in: the supporter's box rises around the bottom and nothing of it lies above (a bowl, not a
        // bookcase's compartment).
        const bool around = box[si].hi.y > a.lo.y + r.contact && within(a, box[si], r.contact);
        const bool roofed = around && coverUnder(a, box[si], surf.all[si], a.lo.y + r.contact, 1e30f).share >= 0.5f;
        if (around && !roofed && !surf.all[si].empty()) add(A.id, sup, "standing in");
        else add(A.id, sup, a.size().y / std::max(a.size().x, a.size().z) < r.flatRatio ? "lying on" : "standing on");
        continue;
      }
      if (builtIn) continue;
      // Standing in: no support, but the bottom is inside another object's box, the footprint within it and the
      // object's own bottom under it (fruit sunk into a bowl; not a door in the opening of its frame).
      for (size_t j = 0; j < n && !support[i]; ++j) {
        const Box& b = box[j];
        if (i == j || isStructural(j) || ancestorOf(A.id, s.objects[j].id)) continue;
        if (within(a, b, r.contact) && a.lo.y >= b.lo.y - r.contact && a.lo.y < b.hi.y - r.contact &&
            (surf.all[j].empty() || coverUnder(a, b, surf.all[j], -1e30f, a.lo.y + r.contact).share >= 0.5f)) {
          add(A.id, s.objects[j].id, "standing in");
          support[i] = s.objects[j].id;
        }
      }
      if (!support[i]) unsupported(i);
    }
  }

  // An object without support: in another object, under one, or against a side.
  void unsupported(size_t i) {
    const SceneObject& A = s.objects[i];
    const Box& a = full[i];
    auto restsOn = [&](size_t j, int o) { return surfaceSupport[j] && rootOf(surfaceSupport[j]) == o; };  // j on o or its parts
    for (size_t j = 0; j < n; ++j) {
      if (i == j || ancestorOf(A.id, s.objects[j].id) || ancestorOf(s.objects[j].id, A.id) || restsOn(j, A.id)) continue;
      const Box& b = box[j];
      // What hangs on A (A passes through its top quarter) holds nothing of A.
      if (overlapDepth(a, b) > r.contact && a.lo.y >= b.hi.y - 0.25f * b.size().y - r.contact && a.hi.y <= b.hi.y + r.contact) continue;
      // In another object (a door in its frame, a curtain around its rod): hanging on it when it passes through A's
      // top quarter, else attached to it.
      if (overlapDepth(a, b) > r.contact) {
        const bool throughTop = b.lo.y >= a.hi.y - 0.25f * a.size().y - r.contact && b.hi.y <= a.hi.y + r.contact;
        add(A.id, s.objects[j].id, throughTop ? "hanging on" : "attached to");
        continue;
      }
      // Under a ceiling or another object's bottom (ceiling lights): attached to a ceiling, else hanging on it.
      const bool under = std::abs(a.hi.y - b.lo.y) <= r.contact && overlap1(a.lo.x, a.hi.x, b.lo.x, b.hi.x) > 0 &&
                         overlap1(a.lo.z, a.hi.z, b.lo.z, b.hi.z) > 0;
      if (under) {
        add(A.id, s.objects[j].id, isStructural(j) ? "attached to" : "hanging on");
        continue;
      }
      // Against a side (pictures, clocks, switches on walls): hanging on when at least hangingMinHeight tall.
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
  void inside() {
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) {
        if (i == j || parent[i] || isStructural(j) || parent[j]) continue;
        if (support[i] && ancestorOf(s.objects[j].id, support[i])) continue;
        const Box& a = full[i];
        const Box& b = full[j];
        bool contained = glm::all(glm::greaterThanEqual(a.lo, b.lo - r.contact)) && glm::all(glm::lessThanEqual(a.hi, b.hi + r.contact));
        if (contained && b.volume() > r.sizeRatio * a.volume() && full[j].volume() > box[j].volume() * 1.5f)
          add(s.objects[i].id, s.objects[j].id, "inside");
      }
    // Objects on one support chain (a cup on a saucer on a table; a book on a shelf's board) are related: no "close by".
    for (size_t i = 0; i < n; ++i) {
      std::set<int> seen;
      for (int p = support[i]; p && seen.insert(p).second; p = support[size_t(rootOf(p) - 1)]) {
        related.insert({s.objects[i].id, rootOf(p)});
        related.insert({rootOf(p), s.objects[i].id});
      }
    }
  }

  // Same as: objects of the same class with the same mesh, or the same geometry up to a rigid motion.
  void sameAs() {
    const std::vector<GeometrySignature> sig = signatures(s);
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) {
        if (i == j || s.objects[i].className != s.objects[j].className) continue;
        if ((s.objects[i].mesh >= 0 && s.objects[i].mesh == s.objects[j].mesh) || sig[i].same(sig[j]))
          out.insert({s.objects[i].id, s.objects[j].id, "same as"});
      }
  }

  // Close by: nearby movable objects without a contact or hierarchy relation (gap under half the mean of their
  // largest sides, within [closeByMin, closeBy]), each among the other's closeByNeighbours nearest: a sofa is close
  // by the coffee table, the rug and the lamp beside it, not by each dish on the table.
  void closeBy() {
    std::vector<std::vector<std::pair<float, size_t>>> candidates(n);
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) {
        if (i == j || !movable(i) || !movable(j) || related.count({s.objects[i].id, s.objects[j].id})) continue;
        const float t = std::clamp(r.closeByShare * 0.5f * (largest(full[i]) + largest(full[j])), r.closeByMin, r.closeBy);
        const float g = gap(full[i], full[j]);
        if (g < t) candidates[i].push_back({g, j});
      }
    for (auto& c : candidates) std::sort(c.begin(), c.end());
    auto nearest = [&](size_t i, size_t j) {
      for (size_t k = 0; k < candidates[i].size() && k < size_t(r.closeByNeighbours); ++k)
        if (candidates[i][k].second == j) return true;
      return false;
    };
    for (size_t i = 0; i < n; ++i)
      for (const auto& [g, j] : candidates[i])
        if (nearest(i, j) && nearest(j, i)) {
          out.insert({s.objects[i].id, s.objects[j].id, "close by"});
          near.insert({i, j});
        }
  }

  // Comparatives between neighbours, as 3DSSG relates them: an object and its supporter (bigger / smaller), close-by
  // pairs and objects of one class (also higher / lower: two cups on different boards). Bigger by the apparent size
  // (the geometric mean of the two largest sides: a curtain is not smaller than a cabinet for its thinness). Never
  // floors, walls, ceilings or floor coverings (a rug lies under what it would be compared with).
  void comparatives() {
    auto covering = [&](size_t i) {
      return support[i] && isStructural(size_t(support[i] - 1)) &&
             full[i].size().y < r.flatRatio * std::max(full[i].size().x, full[i].size().z);
    };
    auto comparable = [&](size_t i) { return movable(i) && !covering(i); };
    auto apparent = [&](size_t i) {
      glm::vec3 d = full[i].size();
      std::array<float, 3> v = {d.x, d.y, d.z};
      std::sort(v.begin(), v.end());
      return std::sqrt(v[1] * v[2]);
    };
    auto compare = [&](size_t i, size_t j, bool heights) {
      if (apparent(i) >= r.biggerRatio * apparent(j)) {
        out.insert({s.objects[i].id, s.objects[j].id, "bigger than"});
        out.insert({s.objects[j].id, s.objects[i].id, "smaller than"});
      }
      if (heights && full[i].lo.y >= full[j].hi.y - r.contact) {
        out.insert({s.objects[i].id, s.objects[j].id, "higher than"});
        out.insert({s.objects[j].id, s.objects[i].id, "lower than"});
      }
    };
    for (size_t i = 0; i < n; ++i) {
      if (!comparable(i)) continue;
      const size_t si = support[i] ? size_t(rootOf(support[i]) - 1) : n;
      if (si < n && comparable(si)) compare(si, i, false), compare(i, si, false);
      for (size_t j = 0; j < n; ++j) {
        if (i == j || !comparable(j) || j == si || (support[j] && size_t(rootOf(support[j]) - 1) == i)) continue;
        if (near.count({i, j}) || s.objects[i].className == s.objects[j].className) compare(i, j, true);
      }
    }
  }

  // Authored relationships (affordances geometry cannot see): extras.relationships [{predicate, object: name}].
  void authored() {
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
  }
};
}  // namespace

std::vector<Relation> deriveRelations(const SceneMesh& s, const RelationRules& r) {
  Derivation d(s, r);
  d.parts();
  d.structure();
  d.contacts();
  d.inside();
  d.sameAs();
  d.closeBy();
  d.comparatives();
  d.authored();
  std::vector<Relation> rel;
  for (const auto& [a, b, p] : d.out) rel.push_back({a, b, p});
  return rel;
}

}  // namespace splatrel
