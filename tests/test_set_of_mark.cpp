// Set-of-Mark: numbering by area, smaller masks drawn on top, marks at interior points inside their masks, the
// drawn numbers are exactly the glyphs; mask files (16-bit PNG, SAM JSON with COCO RLE) and their errors.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <random>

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

// Checks that the label of `a` on `img` shows exactly the glyphs of its number (white on the dark box).
bool labelShowsMark(const Image& img, const MarkAnchor& a) {
  auto g = markGlyphs(std::to_string(a.mark));
  const int s = markGlyphScale(img.width, img.height), pad = s + 1;
  int gw = int(g[0].size()) * s, gh = 7 * s, bw = gw + 2 * pad, bh = gh + 2 * pad;
  int x0 = std::clamp(a.x - bw / 2, 0, std::max(0, img.width - bw)), y0 = std::clamp(a.y - bh / 2, 0, std::max(0, img.height - bh));
  for (int y = 0; y < bh; ++y)
    for (int x = 0; x < bw; ++x) {
      int gx = x - pad, gy = y - pad;
      bool on = gx >= 0 && gy >= 0 && gx < gw && gy < gh && g[gy / s][gx / s] == '#';
      if (img.at(x0 + x, y0 + y, 0) != (on ? 1.0f : 0.08f)) return false;
    }
  return true;
}

}  // namespace

TEST_CASE("Set-of-Mark: area order, smaller on top, interior anchors, exact glyphs, 15% tint", "[som]") {
  const int W = 160, H = 120;
  std::vector<MaskRegion> masks = {
      region(W, H, 7, [](int x, int y) { return x >= 10 && x < 70 && y >= 10 && y < 40; }),        // 1800 px
      region(W, H, 3, [](int x, int y) { return x >= 5 && x < 150 && y >= 50 && y < 115; }),       // largest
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
  const int circle = [&] { for (auto& m : som) if (m.sourceId == 9) return m.mark; return 0; }();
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
  Image img = drawSetOfMark(rgb, map, anchors, 0.15f);
  for (const auto& a : anchors) CHECK(labelShowsMark(img, a));
  // Inside a mask, away from its edge and label: 85% image + 15% mark color; outside every mask: untouched.
  float tint = img.at(140, 105, 0);
  CHECK(std::abs(tint - 0.5f) > 0.01f);
  CHECK(std::abs(tint - 0.5f) < 0.15f * 0.5f + 1e-4f);
  CHECK(img.at(2, 2, 0) == 0.5f);
  // Capped at the largest 2.
  CHECK(somNumbering(masks, 2).size() == 2);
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
    for (const auto& m : marks["marks"]) {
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
  CHECK_THROWS_WITH(loadMasks((dir / "sam.json").string(), 20, 10), Catch::Contains("sam.json") && Catch::Contains("[0].segmentation.size"));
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
