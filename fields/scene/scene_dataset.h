#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/raster/camera.h"
#include "fields/scene/scene_relations.h"
#include "engine/scene/scene_mesh.h"
#include "fields/scene/teacher_sim.h"
#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// How `splatrel scene` places cameras and what it writes.
struct SceneDatasetOptions {
  int views = 100;
  int width = 256, height = 256;
  std::string rig = "hemisphere";  // hemisphere (Fibonacci points above the floor), orbit (one ring), gltf (the file's cameras)
  float fovDeg = 50.0f;            // horizontal field of view
  float distance = 1.6f;           // camera distance in units of the scene's bounding radius
  float elevationDeg = 25.0f;      // orbit rig: elevation above the horizontal
  glm::vec3 up{0, 1, 0};           // world up (glTF is y-up)
  int points = 20000;              // surface samples written to points3D.ply
  bool teacher = true;             // write the simulated teacher (masks/, answers/, teacher.json)
  TeacherNoise noise;              // its noise (TeacherNoise::none() for a perfect teacher)
};

// Area-weighted seeded samples of the triangles, colored by base color x texture.
std::vector<SurfacePoint> sampleSurface(const SceneMesh& scene, size_t count, uint32_t seed);
// Binary PLY: x y z (float), red green blue (uchar), instance (ushort). Atomic.
void writePointCloudPly(const std::string& path, const std::vector<SurfacePoint>& pts);

// The 3DSSG-style relationships.json of a scene: objects {id: class}, relationships [s, o, index, predicate]
// (index into `predicates`, -1 for authored predicates outside it).
nlohmann::json relationshipsJson(const SceneMesh& scene, const std::vector<Relation>& rel, const std::string& scan);

// The scene graph in the ConceptGraphs form: {"nodes": [{id, object_tag, bbox_center, bbox_extent}],
// "edges": [{object1, object2, object_relation}]} (one edge per relationship, ids as in objects.json).
nlohmann::json conceptGraphsJson(const SceneMesh& scene, const std::vector<Relation>& rel);

// Cameras of a rig around the scene bounds (OpenCV convention, looking at the bounds center).
std::vector<Camera> sceneCameras(const SceneMesh& scene, const SceneDatasetOptions& opt);

// Renders every camera and writes DATASET/{transforms.json, objects.json, relationships.json, points3D.ply,
// images/, depth/, instances/} and, with opt.teacher, {masks/, answers/, teacher.json}. Returns the view count.
int writeSceneDataset(VulkanContext& ctx, const SceneMesh& scene, const SceneDatasetOptions& opt, const std::string& outDir);

}  // namespace splatrel
