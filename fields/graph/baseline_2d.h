#pragma once
// The 2D-only baseline (the paper's "2D-only GPT-4 with depth" row): the same teacher answers that supervise the
// field, lifted to 3D per view with depth instead of learned, on the field graph's own instances so that the two
// differ only in where labels and predicates come from. docs/graphs.md has the rules.
#include <string>
#include <vector>

#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/teacher_evidence.h"

namespace splatrel {

// SingleView: each instance pair's predicates from the first view (in store order) that sees both and relates
// or leaves them. Vote: the share of the views seeing both whose answer holds each predicate.
enum class BaselineMode { SingleView, Vote };

// Labels: the teacher's class names of an instance's marks over the views (TeacherEvidence), as shares;
// predicates per mode, "none" for a pair never seen together. `field` gives the instances (same rows as `ev`); the
// kept edges are the predicates above `threshold` (keepEdgesAbove).
PredictedGraph baselineGraph(const TeacherEvidence& ev, const PredictedGraph& field, const Vocabulary& classes,
                             const std::vector<std::string>& predicates, BaselineMode mode, float threshold = 0.5f);

}  // namespace splatrel
