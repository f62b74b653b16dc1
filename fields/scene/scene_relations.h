#pragma once
// The ground-truth relationships of a scene, derived from its geometry (support, attachment, parts, comparatives,
// proximity).
#include <string>
#include <vector>

#include "engine/scene/scene_mesh.h"

namespace splatrel {

// Thresholds of the geometric relationship rules (metres; docs/formats.md explains each rule).
struct RelationRules {
  float contact = 0.01f;           // faces closer than this touch
  float hoverShare = 0.01f;        // an object this share of its height above a surface (an export's float) still rests on it
  float sinkShare = 0.25f;         // a bottom this share of the object's height below a top still rests on it
  float footprintOverlap = 0.5f;   // share of the subject's footprint over its support
  float flatRatio = 0.25f;         // height / largest horizontal size below this: "lying on", else "standing on"
  float hangingMinHeight = 0.15f;  // wall-contact objects at least this tall "hang on", smaller ones are "attached to"
  float closeBy = 0.5f;            // "close by": box gap under closeByShare x the mean of the objects' largest sides,
  float closeByShare = 0.5f;       //   at least closeByMin and at most closeBy
  float closeByMin = 0.1f;
  float lidShare = 0.4f;      // a lid's footprint covers at least this share of its container's top
  float partShare = 0.15f;    // a handle has at most this share of its object's volume
  float sizeRatio = 2.0f;     // volume ratio of a container to what is "inside" it
  float biggerRatio = 1.5f;   // apparent size ratio (geometric mean of the two largest sides) for "bigger than"
  int closeByNeighbours = 3;  // "close by" only among each object's this many nearest candidates (both ways)
};

// A ground-truth edge: subject and object ids (SceneObject::id) and a predicate.
struct Relation {
  int subject = 0, object = 0;
  std::string predicate;
  bool operator==(const Relation& o) const { return subject == o.subject && object == o.object && predicate == o.predicate; }
};

// Predicates the rules can produce, in their index order (index 0 = "none").
const std::vector<std::string>& geometricPredicates();

// Relationships from the objects' boxes, hierarchy, meshes and the authored `extras.relationships`; sorted.
std::vector<Relation> deriveRelations(const SceneMesh& scene, const RelationRules& rules = {});

}  // namespace splatrel
