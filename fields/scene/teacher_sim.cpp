#include "fields/scene/teacher_sim.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

namespace splatrel {

using nlohmann::json;

const std::vector<std::string>& predicateSynonyms(const std::string& p) {
  static const std::map<std::string, std::vector<std::string>> table = {
      {"standing on", {"stands on", "is standing on", "placed on", "on top of"}},
      {"lying on", {"lies on", "is lying on", "resting on"}},
      {"hanging on", {"hangs on", "is hanging on", "mounted on"}},
      {"attached to", {"fixed to", "is attached to", "mounted to"}},
      {"part of", {"is part of", "belongs to", "component of"}},
      {"same as", {"same type as", "identical to", "same object type as"}},
      {"bigger than", {"larger than", "is bigger than"}},
      {"smaller than", {"is smaller than", "tinier than"}},
      {"higher than", {"above", "is higher than"}},
      {"lower than", {"below", "is lower than"}},
      {"close by", {"near", "close to"}},
      {"inside", {"in", "within", "is inside"}},
      {"standing in", {"placed in", "stands in", "sitting in"}},
      {"turns on", {"switches on", "controls", "powers"}}};
  static const std::vector<std::string> empty;
  auto it = table.find(p);
  return it == table.end() ? empty : it->second;
}

json TeacherStats::toJson(const TeacherNoise& n) const {
  auto rate = [](size_t a, size_t b) { return b ? double(a) / double(b) : 0.0; };
  return json{{"configured",
               {{"seed", n.seed},
                {"min_visible", n.minVisible},
                {"miss_object", n.missObject},
                {"paraphrase", n.paraphrase},
                {"wrong", n.wrong},
                {"split_mask", n.splitMask},
                {"merge_mask", n.mergeMask}}},
              {"measured",
               {{"miss_object", rate(objectsMissed, objectsSeen)},
                {"paraphrase", rate(paraphrased, predicates)},
                {"wrong", rate(wrong, predicates)},
                {"omitted_for_visibility", rate(relationsOmittedVisibility, relationsCandidate)},
                {"split_mask", rate(splits, masks)},
                {"merge_mask", rate(merges, masks)}}},
              {"counts",
               {{"objects_seen", objectsSeen},
                {"objects_missed", objectsMissed},
                {"predicates", predicates},
                {"paraphrased", paraphrased},
                {"wrong", wrong},
                {"relations_candidate", relationsCandidate},
                {"relations_omitted_visibility", relationsOmittedVisibility},
                {"masks", masks}}}};
}

namespace {
// Visibility of each object: visible / in-frustum camera-facing surface samples (a sample is visible when the depth
// map at its pixel is within 2% of its own depth and the pixel shows the same object).
std::vector<float> objectVisibility(size_t nObj, const std::vector<SurfacePoint>& samples, const Camera& cam,
                                    const std::vector<uint32_t>& objectMap, const std::vector<float>& depth) {
  const int W = cam.width, H = cam.height;
  std::vector<size_t> inFrustum(nObj + 1, 0), visible(nObj + 1, 0);
  const glm::vec3 camPos = glm::vec3(glm::inverse(cam.viewmat)[3]);
  for (const SurfacePoint& sp : samples) {
    if (sp.object == 0 || sp.object > nObj || glm::dot(sp.normal, camPos - sp.position) <= 0) continue;
    glm::vec3 pc = glm::vec3(cam.viewmat * glm::vec4(sp.position, 1.0f));
    if (pc.z <= 0.01f) continue;
    float x = cam.fx * pc.x / pc.z + cam.cx, y = cam.fy * pc.y / pc.z + cam.cy;
    if (x < 0 || y < 0 || x >= W || y >= H) continue;
    size_t p = size_t(int(y)) * W + size_t(int(x));
    inFrustum[sp.object]++;
    if (objectMap[p] == sp.object && std::abs(depth[p] - pc.z) < 0.02f * pc.z) visible[sp.object]++;
  }
  std::vector<float> out(nObj + 1, 0.0f);
  for (size_t id = 0; id <= nObj; ++id) out[id] = inFrustum[id] ? float(visible[id]) / float(inFrustum[id]) : 0.0f;
  return out;
}

// A view's masks: the object each comes from, whether it is the right half of a split object, and its mark (1..m by
// area, largest first; 0 = merged away).
struct TeacherMask {
  uint32_t object;
  bool splitHalf;
};
struct TeacherMasks {
  std::vector<TeacherMask> masks;
  std::vector<int> order, mark;  // surviving masks by area; each mask's mark
};

// Masks: one per visible object, largest first, SAM-style cap; optional splits and merges (noise, drawn from rng in
// a fixed order). Fills out.masks and out.maskMap.
TeacherMasks teacherMasks(size_t nObj, const Camera& cam, const std::vector<uint32_t>& objectMap, const TeacherNoise& noise,
                          std::mt19937& rng, TeacherStats& st, TeacherView& out) {
  const int W = cam.width, H = cam.height;
  const size_t P = size_t(W) * H;
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<size_t> area(nObj + 1, 0);
  for (size_t p = 0; p < P; ++p) area[objectMap[p]]++;
  std::vector<uint32_t> ids;
  for (uint32_t id = 1; id <= nObj; ++id)
    if (area[id] >= size_t(noise.minMaskPixels)) ids.push_back(id);
  std::stable_sort(ids.begin(), ids.end(), [&](uint32_t a, uint32_t b) { return area[a] > area[b]; });
  if (ids.size() > size_t(noise.maxMasks)) ids.resize(noise.maxMasks);
  TeacherMasks tm;
  std::vector<TeacherMask>& masks = tm.masks;
  std::vector<int> firstMask(nObj + 1, -1), secondMask(nObj + 1, -1), cut(nObj + 1, 0);
  for (uint32_t id : ids) {
    firstMask[id] = int(masks.size());
    masks.push_back({id, false});
    if (u(rng) < noise.splitMask) {  // split at the median column of the object's pixels
      std::vector<int> xs;
      for (size_t p = 0; p < P; ++p)
        if (objectMap[p] == id) xs.push_back(int(p % W));
      std::nth_element(xs.begin(), xs.begin() + xs.size() / 2, xs.end());
      cut[id] = xs[xs.size() / 2];
      secondMask[id] = int(masks.size());
      masks.push_back({id, true});
      st.splits++;
    }
  }
  std::vector<int> maskOfPixel(P, -1);
  for (size_t p = 0; p < P; ++p) {
    const uint32_t id = objectMap[p];
    if (id == 0 || id > nObj || firstMask[id] < 0) continue;
    maskOfPixel[p] = secondMask[id] >= 0 && int(p % W) >= cut[id] ? secondMask[id] : firstMask[id];
  }
  if (noise.mergeMask > 0) {  // merge a mask into a touching, larger one
    std::vector<int> into(masks.size(), -1);
    for (size_t m = 0; m < masks.size(); ++m) {
      if (masks[m].splitHalf || u(rng) >= noise.mergeMask) continue;
      std::map<int, size_t> touch;
      for (size_t p = 0; p < P; ++p) {
        if (maskOfPixel[p] != int(m)) continue;
        int x = int(p % W), y = int(p / W);
        for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
          int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
          int o = maskOfPixel[size_t(yy) * W + xx];
          if (o >= 0 && o != int(m) && into[o] < 0 && !masks[o].splitHalf) touch[o]++;
        }
      }
      if (touch.empty()) continue;
      int target = std::max_element(touch.begin(), touch.end(), [](auto& a, auto& b) { return a.second < b.second; })->first;
      into[m] = target;
      st.merges++;
    }
    for (size_t p = 0; p < P; ++p)
      if (maskOfPixel[p] >= 0 && into[maskOfPixel[p]] >= 0) maskOfPixel[p] = into[maskOfPixel[p]];
  }
  // Re-number the surviving masks by area, largest first: marks 1..m.
  std::vector<size_t> marea(masks.size(), 0);
  for (size_t p = 0; p < P; ++p)
    if (maskOfPixel[p] >= 0) marea[maskOfPixel[p]]++;
  std::vector<int>& order = tm.order;
  for (size_t m = 0; m < masks.size(); ++m)
    if (marea[m] > 0) order.push_back(int(m));
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return marea[a] > marea[b]; });
  std::vector<int>& mark = tm.mark;
  mark.assign(masks.size(), 0);
  out.masks = json::array();
  for (size_t k = 0; k < order.size(); ++k) {
    mark[order[k]] = int(k) + 1;
    out.masks.push_back(
        {{"mark", k + 1}, {"object_id", masks[order[k]].object}, {"area", marea[order[k]]}, {"split", masks[order[k]].splitHalf}});
  }
  st.masks += order.size();
  out.maskMap.assign(P, 0);
  for (size_t p = 0; p < P; ++p)
    if (maskOfPixel[p] >= 0) out.maskMap[p] = uint16_t(mark[maskOfPixel[p]]);
  return tm;
}
}  // namespace

TeacherView simulateTeacherView(const SceneMesh& scene, const std::vector<Relation>& relations, const std::vector<SurfacePoint>& samples,
                                const Camera& cam, const std::vector<uint32_t>& objectMap, const std::vector<float>& depth,
                                const TeacherNoise& noise, uint32_t viewIndex, TeacherStats& st) {
  std::mt19937 rng(noise.seed * 2654435761u + viewIndex * 40503u + 17u);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const size_t nObj = scene.objects.size();

  const std::vector<float> vis = objectVisibility(nObj, samples, cam, objectMap, depth);
  auto visibility = [&](uint32_t id) { return vis[id]; };

  TeacherView out;
  const TeacherMasks tm = teacherMasks(nObj, cam, objectMap, noise, rng, st, out);
  const auto& masks = tm.masks;
  const auto& order = tm.order;
  const auto& mark = tm.mark;

  // The LLM's answer: objects it names (some missed), relations among named, visible-enough objects.
  json objects = json::object();
  std::map<uint32_t, int> markOfObject;  // the object's main (first) surviving mark
  std::set<uint32_t> named;
  for (int m : order) {
    uint32_t id = masks[m].object;
    const std::string& cls = scene.objects[id - 1].className;
    if (masks[m].splitHalf) {
      if (named.count(id)) objects[std::to_string(mark[m])] = cls;
      continue;
    }
    st.objectsSeen++;
    if (u(rng) < noise.missObject) {
      st.objectsMissed++;
      continue;
    }
    objects[std::to_string(mark[m])] = cls;
    markOfObject[id] = mark[m];
    named.insert(id);
  }
  std::map<std::pair<uint32_t, uint32_t>, std::vector<std::string>> pairs;
  const auto& vocab = geometricPredicates();
  for (const Relation& r : relations) {
    if (!markOfObject.count(r.subject) || !markOfObject.count(r.object)) continue;
    st.relationsCandidate++;
    if (visibility(r.subject) < noise.minVisible || visibility(r.object) < noise.minVisible) {
      st.relationsOmittedVisibility++;
      continue;
    }
    std::string p = r.predicate;
    st.predicates++;
    float x = u(rng);
    if (x < noise.wrong) {
      std::string w;
      do w = vocab[1 + size_t(u(rng) * float(vocab.size() - 1)) % (vocab.size() - 1)];
      while (w == p);
      p = w;
      st.wrong++;
    } else if (x < noise.wrong + noise.paraphrase && !predicateSynonyms(p).empty()) {
      const auto& syn = predicateSynonyms(p);
      p = syn[size_t(u(rng) * float(syn.size())) % syn.size()];
      st.paraphrased++;
    }
    pairs[{r.subject, r.object}].push_back(p);
  }
  json rels = json::array();
  for (const auto& [key, preds] : pairs) {
    std::string joined;
    for (const auto& p : preds) joined += (joined.empty() ? "" : ", ") + p;
    rels.push_back({{"s_id", markOfObject[key.first]},
                    {"subject_class", scene.objects[key.first - 1].className},
                    {"o_id", markOfObject[key.second]},
                    {"object_class", scene.objects[key.second - 1].className},
                    {"predicates", joined}});
  }
  out.answer = json{{"objects", objects}, {"relationships_affordances", rels}};
  return out;
}

}  // namespace splatrel
