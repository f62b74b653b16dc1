#pragma once
// The dataset readers inside engine/io (loadDataset in engine/io/dataset.h is the API; it picks one by what the
// folder holds): one file per format (dataset_blender.cpp, dataset_nerfstudio.cpp, dataset_colmap.cpp), the
// transforms frames Blender and nerfstudio share (dataset_transforms.cpp), and what every reader uses
// (dataset.cpp: errors, a view's image, the held-out split).
#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/io/dataset.h"

namespace splatrel::datasets {

// Throws std::runtime_error("FILE: MSG").
[[noreturn]] void fail(const std::string& file, const std::string& msg);
// A view's image from the file as loaded (`full`) for `cam` (already downscaled) with distortion `d`: downscaled,
// composited over the background, undistorted; its alpha kept with DatasetOptions::keepAlpha.
void setViewImage(View& v, const Image& full, const Camera& cam, const Distortion& d, const DatasetOptions& opt);
// Whether the i-th image of a single list (nerfstudio, COLMAP) is held out: every testEvery-th.
bool heldOut(size_t i, const DatasetOptions& opt);

// dataset_transforms.cpp: a JSON file (errors naming it), and the frames of one transforms file, their images
// loaded when `loadImages` (else only their sizes, where the file does not give them).
nlohmann::json readJson(const std::string& path);
std::vector<View> loadTransforms(const std::string& file, const DatasetOptions& opt, bool loadImages);

// Blender: transforms_train.json, the held-out views from transforms_test.json (else transforms_val.json).
void loadBlender(const std::filesystem::path& root, const DatasetOptions& opt, Dataset& ds);
// nerfstudio: a folder with transforms.json (and the point cloud its ply_file_path names; every view trains when
// the split leaves none), or a transforms file named by itself.
void loadNerfstudio(const std::filesystem::path& root, const DatasetOptions& opt, Dataset& ds);
void loadNerfstudioFile(const std::string& file, const DatasetOptions& opt, Dataset& ds);
// COLMAP: sparse/0 (or sparse) with cameras, images and points3D, text or binary; the images in images/.
void loadColmap(const std::filesystem::path& root, const DatasetOptions& opt, Dataset& ds);

}  // namespace splatrel::datasets
