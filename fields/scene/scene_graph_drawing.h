#pragma once
// Scene graphs drawn as SVG and Graphviz dot (support edges as a hierarchy, the rest counted).
#include <string>
#include <vector>

namespace splatrel {

// A scene-graph node to draw: an object id and its label (e.g. "3 cup").
struct GraphNode {
  int id = 0;
  std::string label;
};
// A directed, labelled edge subject -> object.
struct GraphEdge {
  int subject = 0, object = 0;
  std::string predicate;
};

// True for the predicates that say what holds an object up or contains it (drawn as the layout's skeleton).
bool isSupportPredicate(const std::string& predicate);

// Graphviz DOT of the graph: support edges solid, "same as" dashed, the rest dotted and not constraining the layout.
std::string sceneGraphDot(const std::vector<GraphNode>& nodes, const std::vector<GraphEdge>& edges, const std::string& title);

// A self-contained SVG picture: nodes layered by support (supporters below what they hold), support and
// "same as" edges drawn with their predicate; comparative and proximity edges are counted in the caption.
std::string sceneGraphSvg(const std::vector<GraphNode>& nodes, const std::vector<GraphEdge>& edges, const std::string& title);

}  // namespace splatrel
