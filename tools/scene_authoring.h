#pragma once
// The project's own scenes: a small glTF writer for scenes made of boxes and cylinders, and the three authored
// scenes of assets/scenes (living_room, kitchen, office, lounge).
#include <string>
#include <vector>

namespace splatrel {
// Writes the authored scenes into dir as .gltf files (buffers embedded); returns their paths.
std::vector<std::string> writeAuthoredScenes(const std::string& dir);
// Writes dir/studio.gltf, a room furnished with the Khronos sample models of modelsDir (../shared/data/gltf; their
// files are copied to dir/studio_models: third-party, never into assets/); returns its path.
std::string writeStudio(const std::string& dir, const std::string& modelsDir);
}  // namespace splatrel
