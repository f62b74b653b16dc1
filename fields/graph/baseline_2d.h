#pragma once
// The 2D-only baseline (the paper's "2D-only GPT-4 with depth" row): the same teacher answers that supervise the
// field, lifted to 3D per view with depth instead of learned, on the field graph's own instances so that the two
// differ only in where labels and predicates come from. docs/graphs.md has the rules.
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "engine/vulkan/vulkan_context.h"
#include "fields/graph/scene_graph_builder.h"
#include "fields/supervision/relationship_store.h"

namespace splatrel {

// SingleView: each instance pair's predicates from the first view (in store order) that sees both and relates
// or leaves them. Vote: the share of the views seeing both whose answer holds each predicate.
enum class BaselineMode { SingleView, Vote };

// For every view of `views` with a store image (matched by image file stem to the dataset's frames at
// `dataDir`): the Gaussians of `instances` whose centers lie on the view's visible surface (rendered depth) vote
// their instance for the mark under them; a mark belongs to the instance with most votes (>= 3). Labels: the
// teacher's class names of an instance's marks over the views, each counted for the vocabulary class nearest to
// it (text embedding cosine), as shares; predicates per mode.
PredictedGraph baselineGraph(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                             const std::vector<View>& views, const std::string& dataDir, const RelationshipStore& store,
                             const PredictedGraph& instances, TextEncoder& encoder, const Vocabulary& classes,
                             const std::vector<std::string>& predicates, BaselineMode mode);

}  // namespace splatrel
