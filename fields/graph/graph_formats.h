#pragma once
// The files a scene graph is written as, the same for the dataset's ground truth (fields/scene/scene_dataset.cpp)
// and the graph's prediction (`splatrel graph`), so that one reader takes both (docs/formats.md):
//  - scene_graph.json: splatrel's own, {nodes, edges} with boxes, tags and scores;
//  - conceptgraphs_objects.json / conceptgraphs_relations.json: ConceptGraphs' object list (id, object_tag,
//    possible_tags, bbox_center, bbox_extent, caption) and relations (object1, object2 as objects, object_relation,
//    reason);
//  - relationships.json: 3DSSG's, one scan with `scan`, `split`, `objects` and [s, o, predicate id, predicate].
#include <glm/glm.hpp>

#include <string>
#include <utility>
#include <vector>

namespace splatrel {

struct ExportObject {
  int id = 0;
  std::string tag;                                          // the class
  std::vector<std::pair<std::string, float>> possibleTags;  // best first (the ground truth: its class, 1)
  float score = 1.0f;                                       // of the tag
  glm::vec3 boxMin{0.0f}, boxMax{0.0f}, centroid{0.0f};
  size_t gaussians = 0;  // 0: not a prediction (the ground truth has meshes)
};

struct ExportRelation {
  int subject = 0, object = 0;
  std::string predicate;
  float score = 1.0f;
  std::string reason;  // why it was kept (ConceptGraphs' LLM writes one)
};

struct GraphExport {
  std::string scan;
  std::vector<std::string> predicates;  // the vocabulary the predicate ids index
  std::vector<ExportObject> objects;
  std::vector<ExportRelation> relations;
  float edgeThreshold = -1.0f;  // written when >= 0
};

// The four files: (name, contents), in the order above.
std::vector<std::pair<std::string, std::string>> graphFiles(const GraphExport& g);

std::string sceneGraphJson(const GraphExport& g);
std::string conceptGraphsObjectsJson(const GraphExport& g);
std::string conceptGraphsRelationsJson(const GraphExport& g);
std::string relationships3dssgJson(const GraphExport& g);

}  // namespace splatrel
