#pragma once
// The simulated 2D teacher: SAM-style masks and Set-of-Mark answers from the ground truth with configurable noise.
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "engine/raster/camera.h"
#include "engine/scene/scene_mesh.h"
#include "fields/scene/scene_relations.h"
#include "fields/supervision/mask_io.h"

namespace splatrel {

// Noise of the simulated 2D teacher (SAM masks + a multi-modal LLM answering on Set-of-Mark views).
struct TeacherNoise {
  uint32_t seed = 0;
  float minVisible = 0.3f;            // relations of objects less visible than this (visible / in-frustum samples) are omitted
  float missObject = 0.05f;           // probability that the LLM misses a marked object (and its relations)
  float paraphrase = 0.2f;            // probability that a predicate is replaced by a synonym
  float wrong = 0.05f;                // probability that a predicate is replaced by an unrelated one
  float splitMask = 0.0f;             // probability that SAM splits an object's mask in two
  float mergeMask = 0.0f;             // probability that SAM merges a mask with a touching neighbour
  int minMaskPixels = 16;             // smaller visible regions are not masks
  int maxMasks = kSetOfMarkMaxMasks;  // SAM-style cap, largest first
  static TeacherNoise none() {
    TeacherNoise n;
    n.minVisible = 0;
    n.missObject = n.paraphrase = n.wrong = n.splitMask = n.mergeMask = 0;
    return n;
  }
};

// Counts behind the measured rates of one simulation.
struct TeacherStats {
  size_t objectsSeen = 0, objectsMissed = 0;
  size_t predicates = 0, paraphrased = 0, wrong = 0;
  size_t relationsCandidate = 0, relationsOmittedVisibility = 0;
  size_t masks = 0, splits = 0, merges = 0;
  nlohmann::json toJson(const TeacherNoise& n) const;
};

// One view's teacher output.
struct TeacherView {
  std::vector<uint16_t> maskMap;  // per pixel: mark 1..m, 0 = no mask
  nlohmann::json masks;           // [{mark, object_id, area}]: the simulation's ground truth of each mark
  nlohmann::json answer;          // RelationField LLM answer: {objects: {mark: class}, relationships_affordances: [...]}
};

// Simulates the teacher on one rendered view (object id map + depth), given the scene's relations and surface samples.
TeacherView simulateTeacherView(const SceneMesh& scene, const std::vector<Relation>& relations, const std::vector<SurfacePoint>& samples,
                                const Camera& cam, const std::vector<uint32_t>& objectMap, const std::vector<float>& depth,
                                const TeacherNoise& noise, uint32_t viewIndex, TeacherStats& stats);

// Synonyms used for paraphrases (each predicate of geometricPredicates() and the authored ones).
const std::vector<std::string>& predicateSynonyms(const std::string& predicate);

}  // namespace splatrel
