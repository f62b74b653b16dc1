#include "fields/graph/graph_formats.h"

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

namespace splatrel {

using nlohmann::json;

namespace {

json vec3Json(const glm::vec3& v) { return json::array({v.x, v.y, v.z}); }

int predicateId(const std::vector<std::string>& predicates, const std::string& p) {
  const auto it = std::find(predicates.begin(), predicates.end(), p);
  return it == predicates.end() ? -1 : int(it - predicates.begin());
}

// ConceptGraphs' object as it appears in its object list and inside a relation.
json conceptGraphsObject(const ExportObject& o, bool full) {
  json j{{"id", o.id},
         {"object_tag", o.tag},
         {"bbox_center", vec3Json(0.5f * (o.boxMin + o.boxMax))},
         {"bbox_extent", vec3Json(o.boxMax - o.boxMin)}};
  if (!full) return j;
  json tags = json::array();
  for (const auto& [t, s] : o.possibleTags) tags.push_back(t);
  j["possible_tags"] = tags;
  j["caption"] = o.tag;
  j["score"] = o.score;
  if (o.gaussians) j["gaussians"] = o.gaussians;
  return j;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> graphFiles(const GraphExport& g) {
  return {{"scene_graph.json", sceneGraphJson(g)},
          {"conceptgraphs_objects.json", conceptGraphsObjectsJson(g)},
          {"conceptgraphs_relations.json", conceptGraphsRelationsJson(g)},
          {"relationships.json", relationships3dssgJson(g)}};
}

std::string sceneGraphJson(const GraphExport& g) {
  json nodes = json::array(), edges = json::array();
  for (const auto& o : g.objects) {
    json tags = json::array();
    for (const auto& [t, s] : o.possibleTags) tags.push_back({{"tag", t}, {"score", s}});
    json n{{"id", o.id},
           {"class", o.tag},
           {"object_tag", o.tag},
           {"score", o.score},
           {"tags", tags},
           {"centroid", vec3Json(o.centroid)},
           {"bbox_min", vec3Json(o.boxMin)},
           {"bbox_max", vec3Json(o.boxMax)}};
    if (o.gaussians) n["gaussians"] = o.gaussians;
    nodes.push_back(n);
  }
  for (const auto& r : g.relations)
    edges.push_back({{"object1", r.subject},
                     {"object2", r.object},
                     {"object_relation", r.predicate},
                     {"predicate_id", predicateId(g.predicates, r.predicate)},
                     {"score", r.score}});
  json j{{"nodes", nodes}, {"edges", edges}};
  if (g.edgeThreshold >= 0) j["edge_threshold"] = g.edgeThreshold;
  return j.dump(1) + "\n";
}

std::string conceptGraphsObjectsJson(const GraphExport& g) {
  json list = json::array();
  for (const auto& o : g.objects) list.push_back(conceptGraphsObject(o, true));
  return list.dump(1) + "\n";
}

std::string conceptGraphsRelationsJson(const GraphExport& g) {
  std::map<int, const ExportObject*> byId;
  for (const auto& o : g.objects) byId[o.id] = &o;
  json list = json::array();
  for (const auto& r : g.relations) {
    const auto s = byId.find(r.subject), o = byId.find(r.object);
    if (s == byId.end() || o == byId.end()) continue;
    list.push_back({{"object1", conceptGraphsObject(*s->second, false)},
                    {"object2", conceptGraphsObject(*o->second, false)},
                    {"object_relation", r.predicate},
                    {"reason", r.reason}});
  }
  return list.dump(1) + "\n";
}

std::string relationships3dssgJson(const GraphExport& g) {
  json objects = json::object(), rels = json::array();
  for (const auto& o : g.objects) objects[std::to_string(o.id)] = o.tag;
  for (const auto& r : g.relations) rels.push_back(json::array({r.subject, r.object, predicateId(g.predicates, r.predicate), r.predicate}));
  // 3DSSG's loaders read `split` for every scan (3RScan's sub-scene index): one scene, split 0.
  return json({{"predicates", g.predicates},
               {"scans", json::array({{{"scan", g.scan}, {"split", 0}, {"objects", objects}, {"relationships", rels}}})}})
             .dump(1) +
         "\n";
}

}  // namespace splatrel
