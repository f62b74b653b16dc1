#pragma once
// What `splatrel serve` answers with: one fitted run loaded once (Gaussians, field decoders, text encoder, the
// dataset's cameras and instance maps, the scene graph of the field), rendered and queried on request. Every
// method takes the session's lock: one Vulkan queue, one request at a time on it. Bad requests throw BadRequest
// (the server answers 4xx with its message); docs/viewer.md has the API.
#include <nlohmann/json.hpp>

#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/splat_rasterizer.h"
#include "engine/vulkan/vulkan_context.h"
#include "fields/field_query.h"
#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/segmentation.h"
#include "tools/graph_commands.h"

namespace splatrel {

// A request the session refuses: `status` 400 (malformed), 404 (no such view or object), 409 (the run lacks what
// the request needs, e.g. a field).
struct BadRequest : std::runtime_error {
  int status;
  BadRequest(int s, const std::string& m) : std::runtime_error(m), status(s) {}
};

// A request's integer field in lo..hi, checked before any conversion (a JSON number beyond long, a float, a
// string: 400 naming the key).
long requestInteger(const nlohmann::json& r, const char* key, long lo, long hi);

// An encoded picture.
struct EncodedImage {
  std::string mime, bytes;
};
// PNG (lossless) or JPEG (quality 90) of an RGB float image in [0, 1].
EncodedImage encodeImage(const Image& img, bool jpeg);

class ViewerSession {
 public:
  // Loads RUN (and its field when RUN/fields.bin exists); `options` are the graph options (graph's flags).
  ViewerSession(const GraphCommandOptions& options, const std::string& run);

  // Run, dataset, cameras (dataset views as query cameras: docs/formats.md), objects, field and graph status.
  nlohmann::json info();
  // The camera of a request: {"view": I, "split": "train"|"test"} (a dataset view; "width" rescales it) or
  // {"camera": {query-camera JSON}}. At most 1024 x 1024 pixels.
  Camera requestCamera(const nlohmann::json& request);
  // The color render of a camera (its field latents are kept for the queries at that camera).
  EncodedImage render(const Camera& cam, bool jpeg);
  // A relation query at pixel (x, y) of the camera's render: the heat map (PNG, base64) and the graph instances
  // ranked by the mean per-Gaussian relevancy; or an open-vocabulary object query (`object` text). Pictures are PNG
  // unless the request says "format": "jpeg" (as for highlight and segment).
  nlohmann::json query(const Camera& cam, const nlohmann::json& request);
  // The scene graph of the field (built at start): instances with labels and boxes, kept edges.
  nlohmann::json graph();
  // One graph instance highlighted in the camera's render (PNG, base64).
  nlohmann::json highlight(const Camera& cam, int instance, bool jpeg = false);
  // Relationship-guided segmentation ("the cup standing on the table"): the kept instances, and the camera's render
  // with them tinted (PNG, base64).
  nlohmann::json segment(const Camera& cam, const std::string& text, bool jpeg = false);
  // The most interior pixel of a dataset object in a dataset view (scene datasets: their instance maps).
  nlohmann::json anchor(const nlohmann::json& request);

  const std::string& run() const { return run_; }

 private:
  struct SessionView {
    std::string split;
    int index = 0;
    View view;
  };
  const SessionView& datasetView(const nlohmann::json& request) const;
  const FieldView& fieldView(const Camera& cam);  // cached for the last camera
  std::vector<uint16_t> instanceMap(const SessionView& v) const;
  Image tinted(const Camera& cam, const std::vector<int>& instances, const std::vector<int>& others);
  void requireField() const;

  std::mutex mu_;
  std::string run_;
  RunFiles rf_;
  std::unique_ptr<GraphSetup> setup_;  // null: a color-only run
  std::vector<SessionView> views_;
  std::vector<std::pair<int, std::string>> objects_;  // objects.json of scene datasets: id, name
  std::map<std::string, std::string> instanceMaps_;   // scene datasets: frame stem -> instance map file (read at start)
  std::unique_ptr<VulkanContext> ctx_;
  std::unique_ptr<SplatRasterizer> raster_;
  std::unique_ptr<GaussianDeviceArrays> dev_;
  std::unique_ptr<FieldView> cached_;
  std::string cachedKey_;
  std::vector<float> lifted_;
  PredictedGraph graph_;
  Vocabulary classes_, predicates_;
  std::unique_ptr<InstanceRelations> relations_;  // the head's scores on graph_, kept across segment queries (made at the first)
  double startSeconds_ = 0;
};

}  // namespace splatrel
