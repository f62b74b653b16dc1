#pragma once
// The one reader of what `splatrel scene` writes beside a dataset's images (scene_dataset.h writes it): the objects
// (objects.json), the ground-truth relationships in 3DSSG form (relationships.json) and the per-frame instance and
// depth maps transforms.json names. Errors name the file and the field.
#include <map>
#include <string>
#include <vector>

namespace splatrel {

struct SceneObjectEntry {
  int id = 0;
  std::string name;       // the node's name ("cup1")
  std::string className;  // its class ("cup")
};
// DATA/objects.json's objects, in file order; empty when the file is absent (not a scene dataset).
std::vector<SceneObjectEntry> readSceneObjects(const std::string& dataDir);

struct SceneTriple {
  int subject = 0, object = 0;
  std::string predicate;
};
struct SceneRelationships {
  std::map<int, std::string> classOf;   // scans[0].objects: object id -> class
  std::vector<SceneTriple> triples;     // scans[0].relationships: [subject, object, predicate id, predicate]
  std::vector<std::string> predicates;  // "predicates": the vocabulary the ids index (empty where the file has none)
};
bool hasSceneRelationships(const std::string& dataDir);
// DATA/relationships.json; throws when it is absent or malformed.
SceneRelationships readSceneRelationships(const std::string& dataDir);

struct SceneFrameMaps {
  std::string instance;  // 16-bit object ids (0: background)
  std::string depth;     // 16-bit depth in depthUnit metres; empty where the frame has none
};
struct SceneMaps {
  double depthUnit = 0.001;                      // transforms.json's depth_unit_scale_factor
  std::map<std::string, SceneFrameMaps> frames;  // by the image's file stem; frames without an instance map left out
};
// From DATA/transforms.json (paths made absolute); throws when it is absent or malformed.
SceneMaps readSceneMaps(const std::string& dataDir);

}  // namespace splatrel
