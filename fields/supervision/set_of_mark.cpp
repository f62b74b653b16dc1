#include "fields/supervision/set_of_mark.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace splatrel {

namespace {

// Distinct, saturated colors: golden-angle hues.
void markColor(int mark, float rgb[3]) {
  float h = std::fmod(float(mark) * 137.508f, 360.0f) / 60.0f, s = 0.85f, v = 0.95f;
  float c = v * s, x = c * (1 - std::abs(std::fmod(h, 2.0f) - 1)), m = v - c;
  float r = 0, g = 0, b = 0;
  switch (int(h)) {
    case 0:
      r = c, g = x;
      break;
    case 1:
      r = x, g = c;
      break;
    case 2:
      g = c, b = x;
      break;
    case 3:
      g = x, b = c;
      break;
    case 4:
      r = x, b = c;
      break;
    default:
      r = c, b = x;
  }
  rgb[0] = r + m, rgb[1] = g + m, rgb[2] = b + m;
}

}  // namespace

std::vector<int> markInteriorDistance(const std::vector<uint16_t>& map, int W, int H) {
  // Two-pass 3-4 chamfer distance to the nearest pixel of another mark (outside the image counts as another).
  const int inf = 1 << 29;
  std::vector<int> d(map.size(), inf);
  auto same = [&](int x, int y, uint16_t m) { return x >= 0 && y >= 0 && x < W && y < H && map[size_t(y) * W + x] == m; };
  auto relax = [&](int x, int y, int dx, int dy, int w) {
    size_t p = size_t(y) * W + x;
    uint16_t m = map[p];
    int v = same(x + dx, y + dy, m) ? d[size_t(y + dy) * W + (x + dx)] + w : w;
    d[p] = std::min(d[p], v);
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (map[size_t(y) * W + x]) relax(x, y, -1, 0, 3), relax(x, y, 0, -1, 3), relax(x, y, -1, -1, 4), relax(x, y, 1, -1, 4);
  for (int y = H - 1; y >= 0; --y)
    for (int x = W - 1; x >= 0; --x)
      if (map[size_t(y) * W + x]) relax(x, y, 1, 0, 3), relax(x, y, 0, 1, 3), relax(x, y, 1, 1, 4), relax(x, y, -1, 1, 4);
  return d;
}

namespace {
// The box the 5x7-glyph labels used to take (scale = min(W, H) / 160): where anchors keep clear of each other.
// Kept for the anchors, which the teacher, the evaluation's clicks and the viewer use; the drawn labels are
// placed on their own (mark_labels.h).
struct LabelBox {
  int x0, y0, x1, y1;
};
LabelBox labelBoxOf(int W, int H, int x, int y, int mark) {
  const int s = std::max(1, int(std::lround(std::min(W, H) / 160.0))), pad = s + 1;
  const int digits = int(std::to_string(mark).size());
  const int bw = (6 * digits - 1) * s + 2 * pad, bh = 7 * s + 2 * pad;
  int x0 = std::clamp(x - bw / 2, 0, std::max(0, W - bw)), y0 = std::clamp(y - bh / 2, 0, std::max(0, H - bh));
  return {x0, y0, x0 + bw, y0 + bh};
}
}  // namespace

std::vector<MarkAnchor> markAnchors(const std::vector<uint16_t>& map, int W, int H) {
  const std::vector<int> d = markInteriorDistance(map, W, H);
  // Candidates per mark, most interior first; marks placed smallest first (they have the fewest places), each at
  // its most interior pixel whose label box does not cover an already placed label.
  std::map<int, std::vector<std::pair<int, uint32_t>>> cand;  // mark -> (distance, pixel)
  for (size_t p = 0; p < map.size(); ++p)
    if (map[p]) cand[map[p]].push_back({d[p], uint32_t(p)});
  std::vector<int> order;
  for (auto& [m, c] : cand) {
    std::stable_sort(c.begin(), c.end(), [](auto& a, auto& b) { return a.first > b.first; });
    order.push_back(m);
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return cand[a].size() < cand[b].size(); });
  std::vector<LabelBox> placed;
  std::map<int, MarkAnchor> chosen;
  for (int m : order) {
    const auto& c = cand[m];
    size_t pick = 0;
    for (size_t k = 0; k < c.size(); ++k) {
      if (c[k].first * 4 < c[0].first) break;  // stay off the outer quarter of the mask
      int x = int(c[k].second % uint32_t(W)), y = int(c[k].second / uint32_t(W));
      LabelBox b = labelBoxOf(W, H, x, y, m);
      bool free = true;
      for (const LabelBox& o : placed) free &= b.x1 <= o.x0 || o.x1 <= b.x0 || b.y1 <= o.y0 || o.y1 <= b.y0;
      if (free) {
        pick = k;
        break;
      }
    }
    int x = int(c[pick].second % uint32_t(W)), y = int(c[pick].second / uint32_t(W));
    placed.push_back(labelBoxOf(W, H, x, y, m));
    chosen[m] = MarkAnchor{m, x, y, float(c[pick].first) / 3.0f};
  }
  std::vector<MarkAnchor> out;
  for (auto& [m, a] : chosen) out.push_back(a);
  return out;
}

Image drawSetOfMark(const Image& rgb, const std::vector<uint16_t>& map, const std::vector<MarkLabel>& labels, float alpha) {
  Image out = rgb;
  const int W = rgb.width, H = rgb.height;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      uint16_t m = map[size_t(y) * W + x];
      if (!m) continue;
      float c[3];
      markColor(m, c);
      bool edge = false;
      for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        int xx = x + dx, yy = y + dy;
        edge |= xx < 0 || yy < 0 || xx >= W || yy >= H || map[size_t(yy) * W + xx] != m;
      }
      float a = edge ? 0.8f : alpha;
      for (int k = 0; k < 3; ++k) out.at(x, y, k) = (1 - a) * rgb.at(x, y, k) + a * c[k];
    }
  drawMarkLabels(out, labels);
  return out;
}

const std::string& setOfMarkPrompt() {
  static const std::string p =
      "The image shows objects marked with numeric tags (a number on a dark box inside each semi-transparent "
      "colored mask).\n\n"
      "1. Object Identification: Identify all objects in the image by their tag. Create a dict that maps tag_id to "
      "class_name.\n\n"
      "2. Affordance/Relationship Detection: For every pair of tagged objects that are clearly related, describe the "
      "semantic relationships and affordances as a list of dictionaries using the format [s_id: #n1, subject_class: x, "
      "o_id: #n2, object_class: y, predicates: [p1, p2, ...]]. For subjects and objects sharing multiple "
      "relationships/affordances, concatenate predicates with a comma in the [predicate] field.\n\n"
      "- Avoid generic terms like \"next to\" for ambiguous relationships. Instead, specify relationships with precise "
      "relationships and affordances describing spatial relationships [over/under etc.], comparative relationships "
      "[larger/smaller than, similar/same type/color], functional relationships [part of/belonging to, turns on], "
      "support relationships [standing on, hanging on, lying on, attached to].\n"
      "- Do not use left/right; always use 3D consistent relationships.\n"
      "- Always combine a spatial relationship with a semantic, comparative, functional or support relationship using "
      "a comma (e.g., [A] [above, lying on] [B]).\n"
      "- For symmetrical relationships, include both directions (e.g., [A] [above] [B] and [B] [below] [A]).\n"
      "- Even for distant objects highlight if they are [same/similar/same color/same object type]\n\n"
      "Answer with one JSON object and nothing else:\n"
      "{\"objects\": {\"4\": \"floor\", \"7\": \"table\", \"12\": \"chair\"},\n"
      " \"relationships_affordances\": [\n"
      "  {\"s_id\": 7, \"subject_class\": \"table\", \"o_id\": 4, \"object_class\": \"floor\", \"predicates\": \"standing on\"},\n"
      "  {\"s_id\": 12, \"subject_class\": \"chair\", \"o_id\": 13, \"object_class\": \"chair\", \"predicates\": \"next to, same as\"}]}\n";
  return p;
}

}  // namespace splatrel
