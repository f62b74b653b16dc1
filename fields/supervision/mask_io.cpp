#include "fields/supervision/mask_io.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "engine/io/image_io.h"

namespace splatrel {

using nlohmann::json;

namespace {
std::vector<uint8_t> fromCounts(const std::vector<long>& counts, int h, int w, const std::string& where) {
  std::vector<uint8_t> colMajor;
  colMajor.reserve(size_t(h) * w);
  uint8_t v = 0;
  for (long c : counts) {
    if (c < 0 || colMajor.size() + size_t(c) > size_t(h) * w) throw std::runtime_error(where + ": RLE counts exceed the mask size");
    colMajor.insert(colMajor.end(), size_t(c), v);
    v = 1 - v;
  }
  if (colMajor.size() != size_t(h) * w) throw std::runtime_error(where + ": RLE counts do not cover the mask");
  std::vector<uint8_t> out(size_t(h) * w);
  for (int x = 0; x < w; ++x)
    for (int y = 0; y < h; ++y) out[size_t(y) * w + x] = colMajor[size_t(x) * h + y];
  return out;
}
}  // namespace

std::vector<uint8_t> decodeCocoRle(const std::string& s, int h, int w) {
  std::vector<long> counts;
  size_t p = 0;
  while (p < s.size()) {
    long x = 0;
    int k = 0;
    bool more = true;
    while (more) {
      if (p >= s.size() || k > 12) throw std::runtime_error("truncated RLE string");
      long c = long(s[p]) - 48;
      if (c < 0 || c > 63) throw std::runtime_error("RLE string holds a character outside '0'..'o'");
      x |= (c & 0x1f) << (5 * k);
      more = (c & 0x20) != 0;
      ++p;
      ++k;
      if (!more && (c & 0x10)) x |= -1L << (5 * k);
    }
    if (counts.size() > 2) x += counts[counts.size() - 2];
    counts.push_back(x);
  }
  return fromCounts(counts, h, w, "RLE");
}

std::vector<MaskRegion> loadMasks(const std::string& path, int width, int height) {
  std::vector<MaskRegion> out;
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".json") {
    std::ifstream f(path);
    if (!f) throw std::runtime_error(path + ": cannot open the mask file");
    std::stringstream ss;
    ss << f.rdbuf();
    json j = json::parse(ss.str(), nullptr, false);
    if (j.is_discarded()) throw std::runtime_error(path + ": not valid JSON");
    if (j.is_object() && j.contains("annotations")) j = j["annotations"];  // SA-1B style file
    if (!j.is_array()) throw std::runtime_error(path + ": expected a list of masks (SAM automatic-mask JSON)");
    for (size_t i = 0; i < j.size(); ++i) {
      const std::string where = path + ": [" + std::to_string(i) + "].segmentation";
      if (!j[i].is_object() || !j[i].contains("segmentation") || !j[i]["segmentation"].is_object())
        throw std::runtime_error(where + ": missing (expected {size, counts})");
      const json& seg = j[i]["segmentation"];
      if (!seg.contains("size") || !seg["size"].is_array() || seg["size"].size() != 2 || !seg["size"][0].is_number_integer() ||
          !seg["size"][1].is_number_integer())
        throw std::runtime_error(where + ".size: expected [height, width]");
      int h = seg["size"][0].get<int>(), w = seg["size"][1].get<int>();
      if (h != height || w != width)
        throw std::runtime_error(where + ".size: " + std::to_string(w) + "x" + std::to_string(h) + " but the image is " +
                                 std::to_string(width) + "x" + std::to_string(height));
      MaskRegion m;
      m.mark = m.sourceId = int(i) + 1;
      if (!seg.contains("counts")) throw std::runtime_error(where + ".counts: missing");
      try {
        if (seg["counts"].is_string()) {
          m.pixels = decodeCocoRle(seg["counts"].get<std::string>(), h, w);
        } else if (seg["counts"].is_array()) {
          std::vector<long> c;
          for (const auto& v : seg["counts"]) {
            if (!v.is_number_integer()) throw std::runtime_error("non-integer count");
            c.push_back(v.get<long>());
          }
          m.pixels = fromCounts(c, h, w, "RLE");
        } else {
          throw std::runtime_error("expected a string or a list");
        }
      } catch (const std::runtime_error& e) {
        throw std::runtime_error(where + ".counts: " + e.what());
      }
      m.area = size_t(std::count(m.pixels.begin(), m.pixels.end(), 1));
      out.push_back(std::move(m));
    }
    return out;
  }
  int w = 0, h = 0, c = 0;
  std::vector<uint16_t> ids = loadPng16(path, &w, &h, &c);
  if (w != width || h != height)
    throw std::runtime_error(path + ": mask map is " + std::to_string(w) + "x" + std::to_string(h) + " but the image is " +
                             std::to_string(width) + "x" + std::to_string(height));
  if (c != 1) throw std::runtime_error(path + ": mask map must have one channel, has " + std::to_string(c));
  std::map<int, size_t> slot;
  for (size_t p = 0; p < ids.size(); ++p) {
    if (!ids[p]) continue;
    auto [it, fresh] = slot.emplace(ids[p], out.size());
    if (fresh) {
      MaskRegion m;
      m.mark = m.sourceId = ids[p];
      m.pixels.assign(ids.size(), 0);
      out.push_back(std::move(m));
    }
    out[it->second].pixels[p] = 1;
    out[it->second].area++;
  }
  std::sort(out.begin(), out.end(), [](const MaskRegion& a, const MaskRegion& b) { return a.mark < b.mark; });
  return out;
}

std::vector<MaskRegion> somNumbering(std::vector<MaskRegion> masks, int maxMasks) {
  for (auto& m : masks) m.area = size_t(std::count_if(m.pixels.begin(), m.pixels.end(), [](uint8_t v) { return v != 0; }));
  masks.erase(std::remove_if(masks.begin(), masks.end(), [](const MaskRegion& m) { return m.area == 0; }), masks.end());
  std::stable_sort(masks.begin(), masks.end(), [](const MaskRegion& a, const MaskRegion& b) { return a.area > b.area; });
  if (masks.size() > size_t(maxMasks)) masks.resize(size_t(maxMasks));
  for (size_t i = 0; i < masks.size(); ++i) masks[i].mark = int(i) + 1;
  return masks;
}

std::vector<uint16_t> compositeMarks(const std::vector<MaskRegion>& masks, int width, int height) {
  std::vector<const MaskRegion*> order;
  for (const auto& m : masks) order.push_back(&m);
  std::stable_sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->area > b->area; });
  std::vector<uint16_t> map(size_t(width) * height, 0);
  for (const MaskRegion* m : order)
    for (size_t p = 0; p < map.size(); ++p)
      if (m->pixels[p]) map[p] = uint16_t(m->mark);
  return map;
}

}  // namespace splatrel
