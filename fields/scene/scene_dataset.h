#pragma once
// `splatrel scene`: an authored glTF scene rendered to a posed dataset with instance and depth maps, ground truth and
// a simulated teacher.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/raster/camera.h"
#include "fields/graph/graph_formats.h"
#include "fields/scene/scene_relations.h"
#include "engine/scene/scene_mesh.h"
#include "engine/scene/mesh_renderer.h"
#include "fields/scene/teacher_sim.h"
#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// How `splatrel scene` places cameras and what it writes.
struct SceneDatasetOptions {
  int views = 100;
  int width = 256, height = 256;
  // auto (interior when the scene encloses its center, else hemisphere), hemisphere (Fibonacci points above the
  // floor), orbit (one ring), interior (inside the room, looking at its objects), gltf (the file's cameras)
  std::string rig = "auto";
  float fovDeg = 50.0f;        // horizontal field of view
  float distance = 1.6f;       // camera distance in units of the scene's bounding radius
  float elevationDeg = 25.0f;  // orbit rig: elevation above the horizontal
  glm::vec3 up{0, 1, 0};       // world up (glTF is y-up)
  float eyeHeight = 1.6f;      // interior rig: camera heights above the floor (scene units; glTF: metres),
  float tableHeight = 1.0f;    //   alternating, each at most 80% of the room's height
  int points = 20000;          // surface samples written to points3D.ply
  bool teacher = true;         // write the simulated teacher (masks/, answers/, teacher.json)
  TeacherNoise noise;          // its noise (TeacherNoise::none() for a perfect teacher)
};

// Area-weighted seeded samples of the triangles, colored by base color x texture.
std::vector<SurfacePoint> sampleSurface(const SceneMesh& scene, size_t count, uint32_t seed);
// Binary PLY: x y z (float), red green blue (uchar), instance (ushort). Atomic.
void writePointCloudPly(const std::string& path, const std::vector<SurfacePoint>& pts);

// The scene's ground truth as the graph files take it (fields/graph/graph_formats.h: scene_graph.json, ConceptGraphs'
// objects and relations, 3DSSG's relationships.json with predicate ids into geometricPredicates(), -1 outside it):
// the same form `splatrel graph` writes its prediction in.
GraphExport sceneGraphExport(const SceneMesh& scene, const std::vector<Relation>& rel, const std::string& scan);

// Whether the scene closes around its bounds center (a room with walls and ceiling): of the rays from the center
// through a cube map of 6 x 16 x 16 directions, at least 95% hit a surface.
bool enclosesCenter(MeshRenderer& renderer, const SceneMesh& scene);

// The objects a view should show: all but the structural ones (a box spanning at least half the scene's extent
// along two axes: floor, walls, ceiling). All objects when every one is structural.
std::vector<int> objectsOfInterest(const SceneMesh& scene);

// Cameras of the rig opt.rig names (OpenCV convention). hemisphere and orbit look at the bounds center from
// opt.distance bounding radii. interior: for view i, a target among the objects of interest (in turn), 12
// seeded positions in the room's free space (the bounds shrunk by 10% horizontally, at the eye or table height,
// outside every object of interest's box), each rendered at 48x48 looking at the target; the one that shows the
// most of the target (and a quarter weight of the other objects of interest) is kept; a view whose best position
// shows no object of interest is rejected and drawn again (at most 4 x views tries). auto and interior need a
// renderer of the scene; `rigUsed` receives the rig auto chose.
std::vector<Camera> sceneCameras(const SceneMesh& scene, const SceneDatasetOptions& opt, MeshRenderer* renderer = nullptr,
                                 std::string* rigUsed = nullptr);

// What the views of a dataset show: per object (index id - 1), the views with at least the teacher's minimum mask
// of it (TeacherNoise::minMaskPixels, 16); the objects of interest no view shows that much of.
struct SceneCoverage {
  std::string rig;
  std::vector<int> viewsPerObject;
  std::vector<int> unseen;
  int views = 0;
};

// Renders every camera and writes DATASET/{transforms.json, objects.json, relationships.json, points3D.ply,
// coverage.json, images/, depth/, instances/} and, with opt.teacher, {masks/, answers/, teacher.json}. Returns the
// view count.
int writeSceneDataset(VulkanContext& ctx, const SceneMesh& scene, const SceneDatasetOptions& opt, const std::string& outDir,
                      SceneCoverage* coverage = nullptr);

}  // namespace splatrel
