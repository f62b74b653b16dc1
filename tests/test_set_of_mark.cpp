// Set-of-Mark: numbering by area, smaller masks drawn on top, marks at interior points inside their masks, the
// drawn numbers are exactly the glyphs; mask files (16-bit PNG, SAM JSON with COCO RLE) and their errors.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <random>
#include <array>
#include <set>

#include "fields/scene/scene_dataset.h"
#include "fields/supervision/mask_io.h"
#include "fields/supervision/set_of_mark.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tests/coco_rle.h"
#include "tests/gpu_fixture.h"
#include "tests/temp_dir.h"

using namespace splatrel;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

MaskRegion region(int W, int H, int id, const std::function<bool(int, int)>& inside) {
  MaskRegion m;
  m.mark = m.sourceId = id;
  m.pixels.assign(size_t(W) * H, 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) m.pixels[size_t(y) * W + x] = inside(x, y) ? 1 : 0;
  return m;
}

using test::encodeCocoRle;

// A label as drawn: its box dark where the number is not, white strokes of the number inside it (and nowhere
// outside), at least some of both.
bool labelDrawn(const Image& img, const MarkLabel& l) {
  size_t ink = 0, dark = 0;
  for (int y = l.y0; y < l.y1; ++y)
    for (int x = l.x0; x < l.x1; ++x) {
      const float v = img.at(x, y, 0);
      if (v > 0.6f) ++ink;
      else if (std::abs(v - 0.08f) < 1e-6f) ++dark;
      else if (v < 0.08f || v > 1.0f) return false;
    }
  return ink >= 4 && dark > ink;
}

// A crowded view: a grid of cols x rows cells, each its own mask, every other row shifted by half a cell (its end
// cells a cell and a half wide, one cell fewer), small enough that a label takes most of its cell.
std::vector<uint16_t> crowdedMarks(int W, int H, int cols, int rows) {
  std::vector<uint16_t> map(size_t(W) * H, 0);
  const int cw = W / cols, ch = H / rows;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int r = std::min(rows - 1, y / ch), shift = (r % 2) * cw / 2;
      const int c = std::clamp((x + shift) / cw, shift ? 1 : 0, cols - 1);
      map[size_t(y) * W + x] = uint16_t(1 + r * cols + c);
    }
  return map;
}

}  // namespace

TEST_CASE("Set-of-Mark: area order, smaller on top, interior anchors, exact glyphs, 15% tint", "[som]") {
  const int W = 160, H = 120;
  std::vector<MaskRegion> masks = {
      region(W, H, 7, [](int x, int y) { return x >= 10 && x < 70 && y >= 10 && y < 40; }),                 // 1800 px
      region(W, H, 3, [](int x, int y) { return x >= 5 && x < 150 && y >= 50 && y < 115; }),                // largest
      region(W, H, 9, [](int x, int y) { return (x - 100) * (x - 100) + (y - 80) * (y - 80) < 15 * 15; }),  // on top of 3
      // An L shape: its bounding-box centre is outside it.
      region(W, H, 4, [](int x, int y) { return (x >= 90 && x < 100 && y >= 2 && y < 45) || (x >= 90 && x < 155 && y >= 35 && y < 45); }),
      region(W, H, 5, [](int, int) { return false; })};  // empty: dropped
  auto som = somNumbering(masks, 40);
  REQUIRE(som.size() == 4);
  CHECK(som[0].sourceId == 3);
  for (size_t i = 0; i < som.size(); ++i) {
    CHECK(som[i].mark == int(i) + 1);
    if (i) CHECK(som[i].area <= som[i - 1].area);
  }
  auto map = compositeMarks(som, W, H);
  const int circle = [&] {
    for (auto& m : som)
      if (m.sourceId == 9) return m.mark;
    return 0;
  }();
  const int big = som[0].mark;
  CHECK(map[size_t(80) * W + 100] == circle);  // the smaller circle is drawn over the large rectangle
  CHECK(map[size_t(60) * W + 20] == big);
  auto anchors = markAnchors(map, W, H);
  REQUIRE(anchors.size() == 4);
  for (const auto& a : anchors) {
    INFO("mark " << a.mark << " at " << a.x << "," << a.y);
    CHECK(map[size_t(a.y) * W + a.x] == a.mark);
    CHECK(a.interior >= 4.0f);
  }
  Image rgb{W, H, 3, std::vector<float>(size_t(W) * H * 3, 0.5f)};
  const auto labels = placeMarkLabels(map, W, H);
  REQUIRE(labels.size() == 4);
  Image img = drawSetOfMark(rgb, map, labels, 0.15f);
  for (const auto& l : labels) {
    INFO("mark " << l.mark);
    CHECK(labelDrawn(img, l));
    // The L's arms are 10 pixels thick: no label box fits inside; every other mask holds its own.
    const int source = [&] {
      for (auto& m : som)
        if (m.mark == l.mark) return m.sourceId;
      return 0;
    }();
    CHECK(l.insideMask == (source != 4));
  }
  // Inside a mask, away from its edge and label: 85% image + 15% mark color; outside every mask: untouched.
  float tint = img.at(140, 105, 0);
  CHECK(std::abs(tint - 0.5f) > 0.01f);
  CHECK(std::abs(tint - 0.5f) < 0.15f * 0.5f + 1e-4f);
  CHECK(img.at(2, 2, 0) == 0.5f);
  // Capped at the largest 2.
  CHECK(somNumbering(masks, 2).size() == 2);
}

TEST_CASE("Set-of-Mark labels in a crowded view: drawn with the font, never overlapping, each inside its own mask", "[som]") {
  const int W = 192, H = 192;
  const std::vector<uint16_t> map = crowdedMarks(W, H, 8, 8);
  std::set<int> present(map.begin(), map.end());
  REQUIRE(present.size() == 60);
  const auto labels = placeMarkLabels(map, W, H);
  REQUIRE(labels.size() == 60);
  Image rgb{W, H, 3, std::vector<float>(size_t(W) * H * 3, 0.5f)};
  const Image img = drawSetOfMark(rgb, map, labels, 0.15f);
  for (size_t i = 0; i < labels.size(); ++i) {
    const MarkLabel& a = labels[i];
    INFO("mark " << a.mark << " box " << a.x0 << "," << a.y0 << " - " << a.x1 << "," << a.y1 << " font " << a.fontPixels);
    CHECK(a.insideMask);
    CHECK(a.fontPixels >= 9);
    for (int y = a.y0; y < a.y1; ++y)
      for (int x = a.x0; x < a.x1; ++x)
        if (map[size_t(y) * W + x] != a.mark) FAIL_CHECK("box pixel " << x << "," << y << " is mark " << map[size_t(y) * W + x]);
    CHECK(labelDrawn(img, a));
    for (size_t j = i + 1; j < labels.size(); ++j) {
      const MarkLabel& b = labels[j];
      CHECK_FALSE((a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1));
    }
  }
  // The two-digit labels are wider than the one-digit ones: the font's own advance, not a fixed cell.
  CHECK(labels[20].x1 - labels[20].x0 > labels[3].x1 - labels[3].x0);
  // The same labels twice (placement and FreeType rendering are deterministic).
  CHECK(drawSetOfMark(rgb, map, placeMarkLabels(map, W, H), 0.15f).pixels == img.pixels);
}

TEST_CASE("Set-of-Mark on a rendered scene: every mark inside its mask", "[som]") {
  SceneMesh s = loadGltfScene(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/office.gltf");
  SceneDatasetOptions o;
  o.views = 3;
  o.width = o.height = 192;
  o.noise = TeacherNoise::none();
  fs::path dir = test::freshTempDir("som");
  writeSceneDataset(test::gpu(), s, o, dir.string());
  REQUIRE(writeSetOfMarkImages(dir.string(), 40, [](const std::string&) {}) == 3);
  REQUIRE(fs::exists(dir / "som" / "prompt.txt"));
  for (int v = 0; v < 3; ++v) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "frame_%05d", v);
    std::ifstream f(dir / "som" / (std::string(stem) + ".json"));
    json marks = json::parse(f);
    auto masks = somNumbering(loadMasks((dir / "masks" / (std::string(stem) + ".png")).string(), 192, 192), 40);
    auto map = compositeMarks(masks, 192, 192);
    Image img = loadImage((dir / "som" / (std::string(stem) + ".png")).string());
    CHECK(img.width == 192);
    size_t n = 0;
    std::vector<std::array<int, 4>> boxes;
    for (const auto& m : marks["marks"]) {
      if (m.contains("label_box")) {
        const std::array<int, 4> b{m["label_box"][0], m["label_box"][1], m["label_box"][2], m["label_box"][3]};
        for (const auto& o : boxes) CHECK_FALSE((b[0] < o[2] && o[0] < b[2] && b[1] < o[3] && o[1] < b[3]));
        boxes.push_back(b);
      }
      if (!m.contains("anchor")) continue;
      int x = m["anchor"][0], y = m["anchor"][1];
      CHECK(map[size_t(y) * 192 + x] == m["mark"].get<int>());
      ++n;
    }
    CHECK(n == masks.size());
  }
  CHECK(test::gpu().validationMessages() == 0);
  fs::remove_all(dir);
}

TEST_CASE("mask files: COCO RLE round trip, SAM JSON, 16-bit PNG, errors name the file and field", "[som]") {
  CHECK(decodeCocoRle("04", 2, 2) == std::vector<uint8_t>{1, 1, 1, 1});
  std::mt19937 rng(3);
  for (int t = 0; t < 50; ++t) {
    int h = 1 + int(rng() % 40), w = 1 + int(rng() % 40);
    std::vector<uint8_t> m(size_t(h) * w);
    int blob = int(rng() % 3);
    for (auto& v : m) v = (rng() % 7) < uint32_t(blob + 1) ? 1 : 0;
    CHECK(decodeCocoRle(encodeCocoRle(m, h, w), h, w) == m);
  }
  CHECK_THROWS_WITH(decodeCocoRle("0z", 2, 2), Catch::Contains("outside"));
  CHECK_THROWS_WITH(decodeCocoRle("09", 2, 2), Catch::Contains("exceed"));

  fs::path dir = test::freshTempDir("masks");
  std::vector<uint8_t> a(12 * 10, 0), b(12 * 10, 0);
  for (int y = 2; y < 8; ++y)
    for (int x = 1; x < 6; ++x) a[size_t(y) * 12 + x] = 1;
  for (int y = 0; y < 3; ++y)
    for (int x = 6; x < 12; ++x) b[size_t(y) * 12 + x] = 1;
  json sam = json::array({{{"segmentation", {{"size", {10, 12}}, {"counts", encodeCocoRle(a, 10, 12)}}}, {"area", 30}},
                          {{"segmentation", {{"size", {10, 12}}, {"counts", json::array({60, 3, 7, 3, 7, 3, 7, 3, 7, 3, 7, 3, 7})}}}}});
  // The second one is uncompressed: column-major runs (60 zeros = 6 columns, then 3 ones / 7 zeros per column).
  std::ofstream(dir / "sam.json") << sam.dump();
  auto ms = loadMasks((dir / "sam.json").string(), 12, 10);
  REQUIRE(ms.size() == 2);
  CHECK(ms[0].pixels == a);
  CHECK(ms[0].area == 30);
  CHECK(ms[1].pixels == b);
  CHECK_THROWS_WITH(loadMasks((dir / "sam.json").string(), 20, 10),
                    Catch::Contains("sam.json") && Catch::Contains("[0].segmentation.size"));
  std::ofstream(dir / "bad.json") << "[{\"segmentation\": {\"size\": [10, 12]}}]";
  CHECK_THROWS_WITH(loadMasks((dir / "bad.json").string(), 12, 10), Catch::Contains("bad.json") && Catch::Contains("counts"));
  std::ofstream(dir / "junk.json") << "{not json";
  CHECK_THROWS_WITH(loadMasks((dir / "junk.json").string(), 12, 10), Catch::Contains("junk.json"));
  std::vector<uint16_t> ids(12 * 10, 0);
  ids[5] = 300;
  ids[17] = 300;
  ids[40] = 2;
  savePng16((dir / "ids.png").string(), 12, 10, 1, ids);
  auto mp = loadMasks((dir / "ids.png").string(), 12, 10);
  REQUIRE(mp.size() == 2);
  CHECK(mp[1].sourceId == 300);
  CHECK(mp[1].area == 2);
  CHECK_THROWS_WITH(loadMasks((dir / "ids.png").string(), 10, 10), Catch::Contains("ids.png") && Catch::Contains("12x10"));
  fs::remove_all(dir);
}
