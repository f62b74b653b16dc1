#include "fields/scene/scene_graph_drawing.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <set>

namespace splatrel {

bool isSupportPredicate(const std::string& p) {
  static const std::set<std::string> s = {"standing on", "lying on", "hanging on", "attached to", "part of", "inside", "standing in"};
  return s.count(p) > 0;
}

namespace {

std::string escapeXml(const std::string& in) {
  std::string out;
  for (char c : in) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string escapeDot(const std::string& in) {
  std::string out;
  for (char c : in) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

}  // namespace

std::string sceneGraphDot(const std::vector<GraphNode>& nodes, const std::vector<GraphEdge>& edges, const std::string& title) {
  // pack: the unconnected objects of a room (a stool, a window) in rows of three, not one long row (dot -Tsvg).
  std::string s = "digraph \"" + escapeDot(title) +
                  "\" {\n  rankdir=BT;\n  pack=true;\n  packmode=\"array_u3\";\n  node [shape=box, style=rounded, fontname=Helvetica];\n";
  for (const auto& n : nodes) s += "  n" + std::to_string(n.id) + " [label=\"" + escapeDot(n.label) + "\"];\n";
  for (const auto& e : edges) {
    std::string style = isSupportPredicate(e.predicate) ? "solid" : e.predicate == "same as" ? "dashed" : "dotted";
    s += "  n" + std::to_string(e.subject) + " -> n" + std::to_string(e.object) + " [label=\"" + escapeDot(e.predicate) +
         "\", style=" + style + (style == "dotted" ? ", constraint=false, color=gray60" : "") + "];\n";
  }
  return s + "}\n";
}

namespace {
// Where each box goes: layer = 1 + the highest layer among an object's supporters (objects nothing holds are layer
// 0); layers bottom-up, each ordered by the mean x of its supporters.
struct SupportLayout {
  static constexpr double charW = 7.2, boxH = 26, padX = 10, gapX = 18, layerH = 92, margin = 30, titleH = 34;
  std::map<int, std::vector<int>> supporters;
  std::map<int, int> layer;
  std::map<int, double> width, cx;
  int maxLayer = 0;
  double canvasW = 0, canvasH = 0;
  double cy(int id) { return titleH + margin + (maxLayer - layer[id]) * layerH + boxH / 2 + 20; }

  SupportLayout(const std::vector<GraphNode>& nodes, const std::vector<GraphEdge>& edges, const std::string& title) {
    for (const auto& e : edges)
      if (isSupportPredicate(e.predicate)) supporters[e.subject].push_back(e.object);
    std::set<int> visiting;
    std::function<int(int)> layerOf = [&](int id) -> int {
      if (auto it = layer.find(id); it != layer.end()) return it->second;
      if (visiting.count(id)) return 0;  // a cycle in authored relations: break it here
      visiting.insert(id);
      int l = 0;
      for (int s : supporters[id]) l = std::max(l, layerOf(s) + 1);
      visiting.erase(id);
      return layer[id] = l;
    };
    for (const auto& n : nodes) maxLayer = std::max(maxLayer, layerOf(n.id));
    for (const auto& n : nodes) width[n.id] = n.label.size() * charW + 2 * padX;
    std::vector<std::vector<int>> rows(maxLayer + 1);
    for (const auto& n : nodes) rows[layer[n.id]].push_back(n.id);
    std::vector<double> rowW(maxLayer + 1, 0);
    canvasW = title.size() * 8.5 + 2 * margin;
    for (int l = 0; l <= maxLayer; ++l) {
      for (int id : rows[l]) rowW[l] += width[id] + gapX;
      canvasW = std::max(canvasW, rowW[l] - gapX + 2 * margin);
    }
    for (int l = 0; l <= maxLayer; ++l) {  // bottom-up, so a row's supporters are already placed
      auto key = [&](int id) {
        double sum = 0;
        int k = 0;
        for (int s : supporters[id])
          if (cx.count(s)) sum += cx[s], ++k;
        return k ? sum / k : 1e9 + id;
      };
      std::stable_sort(rows[l].begin(), rows[l].end(), [&](int a, int b) { return key(a) < key(b); });
      double x = (canvasW - (rowW[l] - gapX)) / 2;
      for (int id : rows[l]) {
        cx[id] = x + width[id] / 2;
        x += width[id] + gapX;
      }
    }
    canvasH = titleH + margin + (maxLayer + 1) * layerH + 40;
  }
};

// The edges drawn: support, and "same as" (an equivalence) as a chain of each group's members from left to right;
// `undrawn` counts the rest.
std::vector<GraphEdge> drawnEdges(const std::vector<GraphNode>& nodes, const std::vector<GraphEdge>& edges, SupportLayout& L,
                                  size_t& undrawn) {
  auto& cx = L.cx;
  std::map<int, int> group;
  std::function<int(int)> find = [&](int a) { return group.count(a) && group[a] != a ? group[a] = find(group[a]) : a; };
  for (const auto& e : edges)
    if (e.predicate == "same as" && cx.count(e.subject) && cx.count(e.object)) group[find(e.subject)] = find(e.object);
  std::map<int, std::vector<int>> members;
  for (const auto& n : nodes)
    if (group.count(n.id)) members[find(n.id)].push_back(n.id);
  std::vector<GraphEdge> drawn;
  undrawn = 0;
  for (const auto& e : edges) {
    if (isSupportPredicate(e.predicate) && cx.count(e.subject) && cx.count(e.object)) drawn.push_back(e);
    else if (e.predicate != "same as") ++undrawn;
  }
  for (auto& [root, ids] : members) {
    std::sort(ids.begin(), ids.end(), [&](int a, int b) { return cx[a] < cx[b]; });
    for (size_t k = 1; k < ids.size(); ++k) drawn.push_back({ids[k - 1], ids[k], "same as"});
  }
  return drawn;
}
}  // namespace

std::string sceneGraphSvg(const std::vector<GraphNode>& nodes, const std::vector<GraphEdge>& edges, const std::string& title) {
  SupportLayout L(nodes, edges, title);
  const double boxH = SupportLayout::boxH, margin = SupportLayout::margin, canvasW = L.canvasW, canvasH = L.canvasH;
  auto& layer = L.layer;
  auto& width = L.width;
  auto& cx = L.cx;
  auto cy = [&](int id) { return L.cy(id); };

  char buf[512];
  std::string s;
  std::snprintf(buf, sizeof buf,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\" "
                "font-family=\"Helvetica, Arial, sans-serif\" font-size=\"12\">\n",
                canvasW, canvasH, canvasW, canvasH);
  s += buf;
  s += "<defs><marker id=\"arrow\" viewBox=\"0 0 10 10\" refX=\"10\" refY=\"5\" markerWidth=\"7\" markerHeight=\"7\" "
       "orient=\"auto-start-reverse\"><path d=\"M 0 0 L 10 5 L 0 10 z\" fill=\"#444\"/></marker></defs>\n";
  s += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  std::snprintf(buf, sizeof buf, "<text x=\"%.1f\" y=\"22\" font-size=\"15\" font-weight=\"bold\">%s</text>\n", margin,
                escapeXml(title).c_str());
  s += buf;
  size_t undrawn = 0;
  const std::vector<GraphEdge> drawn = drawnEdges(nodes, edges, L, undrawn);
  std::string labels;
  for (const auto& e : drawn) {
    bool support = isSupportPredicate(e.predicate), same = e.predicate == "same as";
    double x1 = cx[e.subject], y1 = cy(e.subject), x2 = cx[e.object], y2 = cy(e.object);
    if (support) {  // from the top of the supporter to the bottom of the held object
      y1 += boxH / 2;
      y2 -= boxH / 2;
      if (layer[e.object] >= layer[e.subject]) y2 += boxH;  // a same-layer edge (cycle): box side to side
    } else {                                                // "same as": an arc between the two boxes' tops
      y1 -= boxH / 2;
      y2 -= boxH / 2;
    }
    if (same) {
      double mx = (x1 + x2) / 2, my = std::min(y1, y2) - 28 - std::abs(x2 - x1) * 0.08;
      std::snprintf(buf, sizeof buf,
                    "<path d=\"M %.1f %.1f Q %.1f %.1f %.1f %.1f\" fill=\"none\" stroke=\"#1f77b4\" stroke-dasharray=\"5,3\"/>\n", x1, y1,
                    mx, my, x2, y2);
      s += buf;
      std::snprintf(buf, sizeof buf,
                    "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" fill=\"#1f77b4\" font-size=\"10\">same as</text>\n", mx,
                    (y1 + my) / 2 + 3);
      labels += buf;
    } else {
      std::snprintf(buf, sizeof buf, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#444\" marker-end=\"url(#arrow)\"/>\n",
                    x1, y1, x2, y2);
      s += buf;
      std::snprintf(buf, sizeof buf,
                    "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\" font-size=\"10\" fill=\"#222\" stroke=\"white\" "
                    "stroke-width=\"3\" paint-order=\"stroke\">%s</text>\n",
                    x1 + 0.3 * (x2 - x1), y1 + 0.3 * (y2 - y1) + 3, escapeXml(e.predicate).c_str());
      labels += buf;
    }
  }
  for (const auto& n : nodes) {
    double w = width[n.id];
    std::snprintf(buf, sizeof buf,
                  "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" rx=\"6\" fill=\"%s\" stroke=\"#333\"/>\n"
                  "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%s</text>\n",
                  cx[n.id] - w / 2, cy(n.id) - boxH / 2, w, boxH, layer[n.id] == 0 ? "#e8e8e8" : "#fff7e0", cx[n.id], cy(n.id) + 4,
                  escapeXml(n.label).c_str());
    s += buf;
  }
  s += labels;
  std::snprintf(buf, sizeof buf,
                "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" fill=\"#666\">%zu objects, %zu relationships; %zu comparative "
                "and proximity edges (bigger/smaller/higher/lower than, close by, ...) not drawn; same-as groups drawn as chains</text>\n",
                margin, canvasH - 12, nodes.size(), edges.size(), undrawn);
  s += buf;
  return s + "</svg>\n";
}

}  // namespace splatrel
