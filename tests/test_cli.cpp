// The splatrel command line as a user runs it: refused runs write nothing, errors name the flag, config.json
// records every option and --resume reads it back.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "engine/io/image_io.h"
#include "engine/io/ply_io.h"
#include "fields/supervision/wordnet_encoder.h"
#include "tests/graph_file_checks.h"
#include "tests/node_tools.h"
#include "tests/shared_data.h"
#include "tests/temp_dir.h"

namespace fs = std::filesystem;

namespace {
struct Result {
  int code = -1;
  std::string output;  // stdout and stderr
};
Result runCli(const std::string& args) {
  std::string cmd = SPLATREL_BINARY;  // appended, not `std::string(...) + ...`: GCC 12 warns falsely on that (-Warray-bounds)
  cmd.append(" ").append(args).append(" 2>&1");
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p);
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  int st = pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}
nlohmann::json readJson(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}
// A tiny posed dataset of the project's own default scene (8 views at 32x32, no teacher).
fs::path tinyScene(const fs::path& dir) {
  fs::path d = dir / "scene";
  Result r = runCli("scene " + std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/living_room.gltf -o " + d.string() +
                    " --views 8 --size 32x32 --no-teacher");
  INFO(r.output);
  REQUIRE(r.code == 0);
  return d;
}
}  // namespace

TEST_CASE("fit refuses bad flags before it writes anything", "[cli][slow]") {
  fs::path dir = splatrel::test::freshTempDir("cli_refuse");
  fs::path data = tinyScene(dir);
  struct Case {
    std::string flags, message;
  };
  // Usage errors exit 2; what the data or the files refuse exits 1.
  for (const Case& c :
       {Case{"--steps -5", "flag --steps must be in [1, 10000000], got -5"},
        Case{"--steps 1e3", "flag --steps expects an integer, got '1e3'"}, Case{"--seed -1", "flag --seed must be in [0, 4294967295]"},
        Case{"--grad-threshold nan", "flag --grad-threshold must be in"},
        Case{"--init grid", "flag --init must be one of auto|random|points, got 'grid'"},
        Case{"--background 2,0,0", "flag --background components must be in [0, 1]"},
        Case{"--downscale 0", "flag --downscale must be in [1, 64], got 0"}, Case{"--no-such-flag 3", "unknown flag '--no-such-flag'"},
        Case{"--fields", "relations/store.bin: no relationship store (build it with `splatrel supervise"},
        Case{"--fields --features 8", "--features 8 differs from --field-channels 16"},
        Case{"--init-ply /nonexistent/splat.ply", "--init-ply /nonexistent/splat.ply: not found"},
        Case{"--init-ply " + (dir / "scene" / "transforms.json").string(), "transforms.json"},
        Case{"--freeze-geometry", "--freeze-geometry trains only the fields: give --fields too"}}) {
    fs::path run = dir / "run";
    Result r = runCli("fit " + data.string() + " -o " + run.string() + " " + c.flags);
    INFO(c.flags << " -> " << r.output);
    const bool fileError = c.flags.find("--init-ply") != std::string::npos || c.message.find("store.bin") != std::string::npos;
    CHECK(r.code == (fileError ? 1 : 2));
    CHECK(r.output.find(c.message) != std::string::npos);
    CHECK_FALSE(fs::exists(run));
  }
  // A dataset that cannot be read is refused before RUN exists too.
  Result r = runCli("fit " + (dir / "missing").string() + " -o " + (dir / "run").string());
  CHECK(r.code != 0);
  CHECK(r.output.find("dataset not found") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "run"));
  fs::remove_all(dir);
}

TEST_CASE("config.json records every fit option, --resume reads it back and flags override it", "[cli]") {
  fs::path dir = splatrel::test::freshTempDir("cli_config");
  fs::path data = tinyScene(dir);
  fs::path run = dir / "run";
  Result r =
      runCli("fit " + data.string() + " -o " + run.string() +
             " --steps 20 --seed 7 --test-every 0 --init-points 500 --lr-opacity 0.04 --reset-every 10 --checkpoint-every 10 --no-eval");
  INFO(r.output);
  REQUIRE(r.code == 0);
  nlohmann::json cfg = readJson(run / "config.json");
  CHECK(cfg.at("seed") == 7);
  CHECK(cfg.at("test_every") == 0);
  CHECK(cfg.at("lr_opacity").get<double>() == Approx(0.04));
  CHECK(cfg.at("reset_every") == 10);
  CHECK(cfg.at("refine_start") == 500);  // defaults are recorded too
  CHECK(cfg.at("ssim_lambda").get<double>() == Approx(0.2));
  CHECK(cfg.contains("data"));
  // Resume with a longer run: the other options come from config.json.
  r = runCli("fit " + data.string() + " -o " + run.string() + " --resume --steps 30 --no-eval");
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(r.output.find("resumed from") != std::string::npos);
  CHECK(r.output.find("at step 20") != std::string::npos);
  nlohmann::json cfg2 = readJson(run / "config.json");
  CHECK(cfg2.at("steps") == 30);
  CHECK(cfg2.at("seed") == 7);
  CHECK(cfg2.at("init_points") == 500);
  CHECK(cfg2.at("lr_opacity").get<double>() == Approx(0.04));
  // A damaged config is refused, naming the file and the key.
  cfg2["sh_degree"] = 9;
  { std::ofstream(run / "config.json") << cfg2.dump(); }
  r = runCli("fit " + data.string() + " -o " + run.string() + " --resume");
  CHECK(r.code != 0);
  CHECK(r.output.find("config.json: \"sh_degree\" must be in [0, 3], got 9") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("fit --learn-background: the learned color in config.json, eval renders over it, a damaged one refused", "[cli][slow]") {
  REQUIRE_SHARED_DATA(beer, "beer-colmap");  // a real capture: opaque photos (the project's scenes have see-through pixels)
  fs::path dir = splatrel::test::freshTempDir("cli_background");
  fs::path data = tinyScene(dir);
  fs::path run = dir / "run";
  Result r = runCli("fit " + beer + " -o " + run.string() + " --learn-background --random-background --steps 10");
  CHECK(r.code != 0);
  CHECK(r.output.find("--learn-background learns one color: not with --random-background") != std::string::npos);
  CHECK_FALSE(fs::exists(run));
  r = runCli("fit " + data.string() + " -o " + run.string() + " --learn-background --steps 10");
  CHECK(r.code != 0);
  CHECK(r.output.find("--learn-background: the images have see-through pixels") != std::string::npos);
  r = runCli("fit " + beer + " -o " + run.string() + " --downscale 16 --learn-background --background 0.5,0.5,0.5 --steps 60");
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(r.output.find("learned background: ") != std::string::npos);
  nlohmann::json cfg = readJson(run / "config.json");
  CHECK(cfg.at("learn_background") == true);
  CHECK(cfg.at("background") == nlohmann::json::array({0.5, 0.5, 0.5}));  // the option as given
  const nlohmann::json learned = cfg.at("learned_background");
  REQUIRE(learned.size() == 3);
  CHECK(learned != cfg.at("background"));
  for (const auto& c : learned) CHECK((c.get<double>() >= 0 && c.get<double>() <= 1));
  // eval renders the held-out views over the learned color: the fit's own evaluation, to the bit.
  const double fitted = readJson(run / "eval.json").at("mean_psnr").get<double>();
  fs::remove(run / "eval.json");
  r = runCli("eval " + run.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(readJson(run / "eval.json").at("mean_psnr").get<double>() == fitted);
  cfg["learned_background"] = nlohmann::json::array({0.5, 2.0, 0.5});
  { std::ofstream(run / "config.json") << cfg.dump(); }
  r = runCli("eval " + run.string());
  CHECK(r.code != 0);
  CHECK(r.output.find("config.json: \"learned_background\" components must be numbers in [0, 1]") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("render --all-test on a run without test views says how to get them", "[cli][slow]") {
  fs::path dir = splatrel::test::freshTempDir("cli_render");
  fs::path data = tinyScene(dir);
  fs::path run = dir / "run";
  Result r = runCli("fit " + data.string() + " -o " + run.string() + " --steps 10 --test-every 0 --init-points 200");
  INFO(r.output);
  REQUIRE(r.code == 0);
  r = runCli("render " + run.string() + " --all-test -o " + (dir / "renders").string());
  INFO(r.output);
  CHECK(r.code != 0);
  CHECK(r.output.find("has no test views") != std::string::npos);
  CHECK(r.output.find("--test-every") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "renders"));
  // With a held-out split the same command renders.
  fs::path run2 = dir / "run2";
  REQUIRE(runCli("fit " + data.string() + " -o " + run2.string() + " --steps 10 --test-every 4 --init-points 200").code == 0);
  r = runCli("render " + run2.string() + " --all-test -o " + (dir / "renders").string());
  INFO(r.output);
  CHECK(r.code == 0);
  CHECK(r.output.find("rendered 2 views") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("query: answers from a fitted field, refuses bad input without writing anything", "[cli][fields][slow]") {
  fs::path dir = splatrel::test::freshTempDir("cli_query");
  fs::path data = dir / "scene";
  Result r = runCli("scene " + std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/living_room.gltf -o " + data.string() +
                    " --views 8 --size 48x48");
  REQUIRE(r.code == 0);
  REQUIRE(runCli("som " + data.string()).code == 0);
  r = runCli("supervise " + data.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  fs::path run = dir / "run";
  r = runCli("fit " + data.string() + " -o " + run.string() +
             " --steps 60 --fields --fields-start 20 --field-pairs 256 --test-every 4 --no-eval");
  INFO(r.output);
  REQUIRE(r.code == 0);
  REQUIRE(fs::exists(run / "fields.bin"));
  fs::path out = dir / "q";
  struct Case {
    std::string flags, message;
  };
  for (const Case& c : {Case{"--view 0 --click 100,5 --relation 'standing on'", "click 100,5 is outside the 48x48 image"},
                        Case{"--view 0 --click 0,0 --relation 'standing on'", "is on background"},
                        Case{"--view 0 --click 20,20 --relation ' '", "--relation is empty"},
                        Case{"--view 0 --relation 'standing on'", "--relation needs --click X,Y"},
                        Case{"--view 9 --click 20,20 --relation 'on'", "--view 9 is out of range: the test split has 2 views"},
                        Case{"--view 0 --click 20,20 --relation on --role above", "--role must be one of subject|object"},
                        Case{"--view 0 --click-object nothing --relation on", "no object 'nothing'"},
                        Case{"--view 0 --click 20,20 --relation on --text-encoder table:/nonexistent.jsonl", "/nonexistent.jsonl"}}) {
    r = runCli("query " + run.string() + " -o " + out.string() + " " + c.flags);
    INFO(c.flags << " -> " << r.output);
    CHECK(r.code != 0);
    CHECK(r.output.find(c.message) != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
  // A run without fields is refused, naming the missing file.
  fs::path plain = dir / "plain";
  REQUIRE(runCli("fit " + data.string() + " -o " + plain.string() + " --steps 10 --no-eval").code == 0);
  // Evaluation at another resolution than the fit's, beside the fit's own eval.json; a bad factor refused.
  r = runCli("eval " + plain.string() + " --downscale 2");
  INFO(r.output);
  CHECK(r.code == 0);
  CHECK(fs::exists(plain / "eval_downscale2.json"));
  CHECK_FALSE(fs::exists(plain / "eval.json"));
  r = runCli("eval " + plain.string() + " --downscale 65");
  CHECK(r.code == 2);
  CHECK(r.output.find("flag --downscale must be in [0, 64], got 65") != std::string::npos);
  r = runCli("eval " + plain.string() + " --radius 3");  // a flag of another protocol is refused, not ignored
  CHECK(r.code == 2);
  CHECK(r.output.find("--radius is an option of eval --graph") != std::string::npos);
  r = runCli("query " + plain.string() + " --view 0 --click-object table --relation on -o " + out.string());
  CHECK(r.code != 0);
  CHECK(r.output.find("fields.bin: not found (was the run fitted with --fields?)") != std::string::npos);
  // A good query writes its maps and the per-instance scores.
  r = runCli("query " + run.string() + " --view 1 --click-object floor --relation 'standing on' --object cup --gaussians " +
             (dir / "g.ply").string() + " -o " + out.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  for (const char* f :
       {"render.png", "standing_on_heat.png", "standing_on_relevancy.png", "standing_on_compare.png", "object_cup_heat.png", "query.json"})
    CHECK(fs::exists(out / f));
  nlohmann::json q = readJson(out / "query.json");
  CHECK(q.at("queries").size() == 2);
  CHECK(q.at("queries")[0].at("instances").size() > 1);
  CHECK(q.at("queries")[1].at("class_match") == "cup");  // the class's own name
  // A paraphrase of a class asks for the class (with WordNet installed: class_match.h).
  if (fs::exists(fs::path(splatrel::WordNetTextEncoder::defaultDir()) / "data.noun")) {
    fs::path out3 = dir / "q_carpet";
    r = runCli("query " + run.string() + " --view 1 --object carpet -o " + out3.string());
    INFO(r.output);
    REQUIRE(r.code == 0);
    CHECK(r.output.find("object \"carpet\" (carpet -> rug 0.") != std::string::npos);
    CHECK(readJson(out3 / "query.json").at("queries")[0].at("class_match").get<std::string>().rfind("carpet -> rug 0.", 0) == 0);
  }
  // The per-Gaussian relevancy as a PLY property that viewers can color by; the file stays a readable 3DGS PLY.
  std::ifstream g(dir / "g.ply", std::ios::binary);
  std::string header(4096, '\0');
  g.read(header.data(), long(header.size()));
  CHECK(header.find("property float relevancy_standing_on\nend_header") != std::string::npos);
  CHECK(splatrel::readGaussianPly((dir / "g.ply").string()).count == splatrel::readGaussianPly((run / "point_cloud.ply").string()).count);
  // The same camera from a file and the query point as a world point: the same render, the click's instance.
  {
    nlohmann::json cam = q.at("camera");
    fs::path camFile = dir / "camera.json";
    std::ofstream(camFile) << cam.dump();
    const auto& qp = q.at("query_point");
    char point[128];
    std::snprintf(point, sizeof point, "%.9g,%.9g,%.9g", qp[0].get<double>(), qp[1].get<double>(), qp[2].get<double>());
    fs::path out2 = dir / "q2";
    r = runCli("query " + run.string() + " --camera " + camFile.string() + " --point " + point + " --relation 'standing on' -o " +
               out2.string());
    INFO(r.output);
    REQUIRE(r.code == 0);
    // The pose goes through a camera-to-world matrix and back: a last-bit difference may move a pixel by one level.
    splatrel::Image a = splatrel::loadImage((out / "render.png").string()), b = splatrel::loadImage((out2 / "render.png").string());
    REQUIRE(a.pixels.size() == b.pixels.size());
    float worst = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i) worst = std::max(worst, std::abs(a.pixels[i] - b.pixels[i]));
    CHECK(worst <= 2.5f / 255.0f);
    nlohmann::json q2 = readJson(out2 / "query.json");
    CHECK(q2.at("split") == "camera");
    CHECK(q2.at("click") == q.at("click"));
    for (const Case& c :
         {Case{"--camera " + camFile.string() + " --view 0 --point 0,0,0 --relation on", "give --view I or --camera FILE, not both"},
          Case{"--camera " + (dir / "none.json").string() + " --click 20,20 --relation on", "none.json: cannot open"},
          Case{"--camera " + (run / "config.json").string() + " --click 20,20 --relation on", "config.json: missing 'transform_matrix'"},
          Case{"--camera " + camFile.string() + " --click-object floor --relation on", "--click-object needs a dataset view"},
          Case{"--view 0 --point 1,2 --relation on", "--point expects X,Y,Z"},
          Case{"--view 0 --point 100,100,100 --relation on", "is in empty space"},
          Case{"--view 0 --click 20,20 --point 0,0,0 --relation on", "give one of --click, --click-object and --point"}}) {
      fs::path bad = dir / "q3";
      r = runCli("query " + run.string() + " -o " + bad.string() + " " + c.flags);
      INFO(c.flags << " -> " << r.output);
      CHECK(r.code != 0);
      CHECK(r.output.find(c.message) != std::string::npos);
      CHECK_FALSE(fs::exists(bad));
    }
  }
  // Fields on a splat made elsewhere, its geometry frozen: every Gaussian parameter stays bit for bit.
  {
    fs::path frozen = dir / "frozen";
    r = runCli("fit " + data.string() + " -o " + frozen.string() + " --init-ply " + (plain / "point_cloud.ply").string() +
               " --freeze-geometry --fields --steps 40 --field-pairs 256 --test-every 4 --no-eval");
    INFO(r.output);
    REQUIRE(r.code == 0);
    auto before = splatrel::readGaussianPly((plain / "point_cloud.ply").string());
    auto after = splatrel::readGaussianPly((frozen / "point_cloud.ply").string());
    REQUIRE(after.count == before.count);
    for (auto g : {splatrel::ParamGroup::Means, splatrel::ParamGroup::LogScales, splatrel::ParamGroup::Quats,
                   splatrel::ParamGroup::OpacityLogits, splatrel::ParamGroup::ShCoeffs})
      CHECK(after.group(g) == before.group(g));
    CHECK(after.featureChannels == 16);
    CHECK(fs::exists(frozen / "fields.bin"));
    CHECK(readJson(frozen / "config.json").at("freeze_geometry") == true);
  }
  r = runCli("eval " + run.string() + " --fields");
  INFO(r.output);
  CHECK(r.code == 0);
  CHECK(fs::exists(run / "fields_eval.json"));
  fs::remove_all(dir);
}

TEST_CASE("graph: a scene graph from a fitted field, the same bytes twice, bad input refused without output",
          "[cli][fields][graph][slow]") {
  fs::path dir = splatrel::test::freshTempDir("cli_graph");
  fs::path data = dir / "scene";
  Result r = runCli("scene " + std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/living_room.gltf -o " + data.string() +
                    " --views 12 --size 48x48");
  REQUIRE(r.code == 0);
  REQUIRE(runCli("som " + data.string()).code == 0);
  REQUIRE(runCli("supervise " + data.string()).code == 0);
  fs::path run = dir / "run";
  r = runCli("fit " + data.string() + " -o " + run.string() +
             " --steps 150 --fields --fields-start 50 --field-pairs 512 --test-every 6 --no-eval");
  INFO(r.output);
  REQUIRE(r.code == 0);
  fs::path out = dir / "graph";
  struct Case {
    std::string flags, message;
  };
  const std::string empty = (dir / "empty.txt").string();
  std::ofstream(empty) << "# nothing\n";
  for (const Case& c :
       {Case{"--vocab " + (dir / "nowhere").string(), "not a folder"},
        Case{"--classes " + empty, "empty.txt: the vocabulary file has no phrase"},
        Case{"--classes " + (dir / "missing.txt").string(), "missing.txt: cannot open"},
        Case{"--threshold 2", "flag --threshold must be in [0.01, 0.99], got 2"},
        Case{"--latents both", "--latents must be one of lifted|own"}, Case{"--vocab " + dir.string() + " --classes " + empty, "not both"},
        Case{"--colour red", "unknown flag '--colour'"}}) {
    r = runCli("graph " + run.string() + " -o " + out.string() + " " + c.flags);
    INFO(c.flags << " -> " << r.output);
    CHECK(r.code != 0);
    CHECK(r.output.find(c.message) != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
  fs::path plain = dir / "plain";
  REQUIRE(runCli("fit " + data.string() + " -o " + plain.string() + " --steps 10 --no-eval").code == 0);
  r = runCli("graph " + plain.string() + " -o " + out.string());
  CHECK(r.code != 0);
  CHECK(r.output.find("fields.bin: not found (was the run fitted with --fields?)") != std::string::npos);
  CHECK_FALSE(fs::exists(out));

  r = runCli("graph " + run.string() + " -o " + out.string() + " --split");
  INFO(r.output);
  REQUIRE(r.code == 0);
  for (const char* f :
       {"scene_graph.json", "relationships.json", "objects.json", "scene_graph.svg", "scene_graph.dot", "gaussians.ply", "graph.json"})
    CHECK(fs::exists(out / f));
  const nlohmann::json sg = readJson(out / "scene_graph.json"), rel = readJson(out / "relationships.json");
  REQUIRE(sg.at("nodes").size() >= 2);
  CHECK(rel.at("scans")[0].at("objects").size() == sg.at("nodes").size());
  CHECK(rel.at("predicates")[0] == "none");
  for (const auto& n : sg.at("nodes")) {
    CHECK(n.at("tags").size() >= 1);
    CHECK(n.at("gaussians").get<int>() > 0);
  }
  size_t split = 0;
  for (const auto& e : fs::directory_iterator(out / "instances")) split += e.path().extension() == ".ply";
  CHECK(split == sg.at("nodes").size());
  std::ifstream g(out / "gaussians.ply", std::ios::binary);
  std::string header(8192, '\0');
  g.read(header.data(), long(header.size()));
  CHECK(header.find("property int instance_id\nproperty int class_id\nend_header") != std::string::npos);
  splatrel::test::checkGraphFiles(out, sg.at("nodes").size(), sg.at("edges").size());
  // The labels as another tool reads them: splat-transform's CSV of gaussians.ply has integer id columns.
  if (const std::string tool = splatrel::test::splatTransform(); !tool.empty()) {
    REQUIRE(splatrel::test::convertSplat(tool, out / "gaussians.ply", dir / "labels.csv"));
    std::ifstream csv(dir / "labels.csv");
    std::string line;
    REQUIRE(std::getline(csv, line));
    const auto cols = [](const std::string& l) {
      std::vector<std::string> c;
      std::stringstream ss(l);
      for (std::string x; std::getline(ss, x, ',');) c.push_back(x);
      return c;
    };
    const std::vector<std::string> names = cols(line);
    const size_t inst = size_t(std::find(names.begin(), names.end(), "instance_id") - names.begin()),
                 cls = size_t(std::find(names.begin(), names.end(), "class_id") - names.begin());
    REQUIRE(inst < names.size());
    REQUIRE(cls < names.size());
    long maxInstance = -1, rows = 0;
    bool integers = true;
    for (; std::getline(csv, line); ++rows) {
      const std::vector<std::string> c = cols(line);
      REQUIRE(c.size() == names.size());
      for (size_t k : {inst, cls}) integers = integers && c[k].find_first_not_of("-0123456789") == std::string::npos;
      maxInstance = std::max(maxInstance, std::stol(c[inst]));
    }
    CHECK(integers);
    CHECK(rows > 0);
    CHECK(maxInstance == long(sg.at("nodes").size()));
  }
  // The same inputs give the same files; a second run replaces the folder.
  fs::path again = dir / "graph2";
  REQUIRE(runCli("graph " + run.string() + " -o " + again.string() + " --split").code == 0);
  for (const char* f : {"scene_graph.json", "relationships.json", "conceptgraphs_objects.json", "conceptgraphs_relations.json",
                        "objects.json", "scene_graph.svg", "gaussians.ply"})
    CHECK(splatrel::readFileBytes((out / f).string()) == splatrel::readFileBytes((again / f).string()));
  REQUIRE(runCli("graph " + run.string() + " -o " + again.string()).code == 0);
  CHECK_FALSE(fs::exists(again / "instances"));
  // The protocol on the same run: recalls printed and written.
  r = runCli("eval " + run.string() + " --graph");
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(r.output.find("objects: R@5") != std::string::npos);
  const nlohmann::json ev = readJson(run / "graph_eval.json");
  CHECK(ev.at("objects").at("observable").get<int>() > 0);
  CHECK(ev.at("relationships").at("r50").get<double>() >= 0.0);
  // What the graph gets wrong: its kept edges are the ones graph wrote (same bits), judged against the ground truth.
  CHECK(r.output.find("edges (fused rule, threshold 0.50): ") != std::string::npos);
  CHECK(ev.at("edges").at("rule") == "fused");
  CHECK(readJson(out / "graph.json").at("edge_rule") == "fused");
  // Where the time went, per stage, in both.
  for (const char* stage : {"load", "observe masks", "lift latents", "instances and pairs", "teacher evidence", "write"})
    CHECK(readJson(out / "graph.json").at("stage_seconds").at(stage).get<double>() >= 0.0);
  CHECK(ev.at("stage_seconds").at("ground truth").get<double>() >= 0.0);
  CHECK(r.output.find("stages: load ") != std::string::npos);
  CHECK(ev.at("edges").at("kept").get<size_t>() == sg.at("edges").size());
  CHECK(ev.at("edges").at("correct").get<int>() <= ev.at("edges").at("kept").get<int>());
  CHECK(ev.at("edges").at("truth").get<int>() > 0);
  CHECK(ev.at("instance_ratio").get<double>() == Approx(double(sg.at("nodes").size()) / ev.at("objects").at("observable").get<double>()));
  CHECK(ev.at("field").at("edge_ratio").get<double>() == Approx(double(sg.at("edges").size()) / ev.at("edges").at("truth").get<double>()));
  int keptPer = 0;
  for (const auto& [p, row] : ev.at("per_predicate").items()) keptPer += row.at("edges_kept").get<int>();
  CHECK(keptPer == ev.at("edges").at("kept").get<int>());
  r = runCli("eval " + plain.string() + " --graph");
  CHECK(r.code != 0);
  // The instances came from the training views' masks (the dataset has them); the embedding modes on request.
  CHECK(readJson(out / "graph.json").at("instance_rule") == "masks");
  CHECK(ev.at("instance_rule") == "masks");
  const fs::path byModes = dir / "graph_modes";
  r = runCli("graph " + run.string() + " -o " + byModes.string() + " --instances modes");
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(readJson(byModes / "graph.json").at("instance_rule") == "modes");
  CHECK(readJson(byModes / "scene_graph.json").at("nodes").size() >= 1);
  r = runCli("graph " + run.string() + " -o " + byModes.string() + " --instances voxels");
  CHECK(r.code != 0);
  CHECK(r.output.find("--instances must be one of auto|masks|modes, got 'voxels'") != std::string::npos);
  // The field's scores above the threshold alone, on request.
  const fs::path byThreshold = dir / "graph_threshold";
  r = runCli("graph " + run.string() + " -o " + byThreshold.string() + " --edge-rule threshold");
  REQUIRE(r.code == 0);
  CHECK(readJson(byThreshold / "graph.json").at("edge_rule") == "threshold");
  r = runCli("graph " + run.string() + " -o " + byThreshold.string() + " --edge-rule vote");
  CHECK(r.code != 0);
  CHECK(r.output.find("--edge-rule must be one of fused|threshold, got 'vote'") != std::string::npos);
  // Relationship-guided segmentation: bad text refused without output, a good query answered with its files.
  fs::path seg = dir / "segment";
  for (const Case& c : {Case{"' '", "the query text is empty"}, Case{"'the table'", "cannot find a relation in 'the table'"},
                        Case{"'the zebra standing on the floor'", "no class like 'zebra'"},
                        Case{"'the chair standing on the'", "no object after the relation 'standing on'"},
                        Case{"'the chair standing on the floor' --view 9", "--view 9 is out of range"}}) {
    r = runCli("segment " + run.string() + " " + c.flags + " -o " + seg.string());
    INFO(c.flags << " -> " << r.output);
    CHECK(r.code != 0);
    CHECK(r.output.find(c.message) != std::string::npos);
    CHECK_FALSE(fs::exists(seg));
  }
  r = runCli("segment " + run.string() + " 'what stands on the floor' --view 0 --view 1 -o " + seg.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  for (const char* f : {"segment.json", "gaussians.ply", "mask_test_000.png", "mask_test_001.png", "picture_test_000.png"})
    CHECK(fs::exists(seg / f));
  const nlohmann::json sj = readJson(seg / "segment.json");
  CHECK(sj.at("parsed").at("subject") == "");
  CHECK(sj.at("parsed").at("object") == "floor");
  CHECK(sj.at("object_class") == "floor");
  CHECK(sj.at("parsed").at("predicates")[0].get<std::string>().find("stand") != std::string::npos);
  CHECK(sj.at("candidates").size() >= 1);
  // A paraphrase of the object's class takes the class and says so (with WordNet installed).
  if (fs::exists(fs::path(splatrel::WordNetTextEncoder::defaultDir()) / "data.noun")) {
    fs::path seg2 = dir / "segment2";
    r = runCli("segment " + run.string() + " 'what stands on the carpet' --view 0 -o " + seg2.string());
    INFO(r.output);
    REQUIRE(r.code == 0);
    CHECK(r.output.find("object carpet -> rug 0.") != std::string::npos);
    const nlohmann::json sj2 = readJson(seg2 / "segment.json");
    CHECK(sj2.at("object_class") == "rug");
    CHECK(sj2.at("object_match").get<std::string>().rfind("carpet -> rug 0.", 0) == 0);
  }
  std::ifstream sp(seg / "gaussians.ply", std::ios::binary);
  std::string sh(8192, '\0');
  sp.read(sh.data(), long(sh.size()));
  CHECK(sh.find("property float segment\nproperty int instance_id\nend_header") != std::string::npos);
  // The report: one self-contained page with the evaluations and the included pictures.
  const fs::path page = dir / "report.html";
  r = runCli("report " + run.string() + " -o " + page.string() + " --include " + (dir / "nowhere").string());
  CHECK(r.code != 0);
  CHECK(r.output.find("nowhere: not a folder") != std::string::npos);
  CHECK_FALSE(fs::exists(page));
  // A folder of figures beside the run's outputs (the main job includes docs/figures): every SVG in it shows.
  const fs::path figures = dir / "figures";
  fs::create_directories(figures);
  std::ofstream(figures / "designs_compared.svg") << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"4\" height=\"4\"></svg>\n";
  r = runCli("report " + run.string() + " -o " + page.string() + " --include " + out.string() + " --include " + seg.string() +
             " --include " + figures.string());
  INFO(r.output);
  REQUIRE(r.code == 0);
  const std::string html = splatrel::readFileBytes(page.string());
  for (const char* s : {"<h2>Scene graph (3DSSG protocol)", "relationship field", "2D baseline, vote of views", "data:image/png;base64,",
                        "data:image/svg+xml;base64,", "predicted scene graph", "what stands on the floor", "<h2>Training", "<polyline",
                        "Held-out views: render | photo", "ms per step", "splatrel fit ", "<th>edge precision</th>",
                        "x the observable objects", "<th>edges as subject</th>", "fused rule", "figures/designs_compared.svg"})
    CHECK(html.find(s) != std::string::npos);
  CHECK(html.find("src=\"file:") == std::string::npos);  // nothing outside the page
  CHECK(html.find(dir.string()) == std::string::npos);   // paths relative to the page, not the machine's
}

TEST_CASE("every command answers --help and help CMD with its usage and flags and usage errors exit 2 while runtime errors exit 1",
          "[cli][slow]") {
  for (const std::string cmd : {"fit", "render", "eval", "query", "graph", "segment", "report", "serve", "export", "scene", "make-scenes",
                                "bench", "som", "ask", "supervise", "devices"}) {
    for (const std::string& form : {cmd + " --help", cmd + " -h", "help " + cmd}) {
      const Result r = runCli(form);
      INFO(form << " -> " << r.output.substr(0, 400));
      CHECK(r.code == 0);
      CHECK(r.output.find("usage:\n  splatrel " + cmd) != std::string::npos);
    }
  }
  // The flags listed are the ones the parser takes (graph's, e.g., which docs/cli.md alone listed before).
  const Result graph = runCli("graph --help");
  for (const char* flag : {"--radius", "--min-size", "--mix-distance", "--threshold", "--vocab"})
    CHECK(graph.output.find(flag) != std::string::npos);
  CHECK(runCli("fit --help").output.find("--steps N") != std::string::npos);
  const Result version = runCli("--version");
  CHECK(version.code == 0);
  CHECK(version.output.rfind("splatrel 0.", 0) == 0);
  CHECK(version.output.find("(commit ") != std::string::npos);
  CHECK(version.output.find("vulkan device: ") != std::string::npos);
  const Result unknown = runCli("frobnicate");
  CHECK(unknown.code == 2);
  CHECK(unknown.output.find("splatrel help") != std::string::npos);
  CHECK(std::count(unknown.output.begin(), unknown.output.end(), '\n') <= 2);  // a short message, not the whole usage
  CHECK(runCli("help frobnicate").code == 2);
  CHECK(runCli("render").code == 2);  // arguments missing
  CHECK(runCli("render /nonexistent/run -o /tmp/x --bogus").code == 2);
  CHECK(runCli("serve /nonexistent/run --port 1e3").code == 2);
  CHECK(runCli("serve /nonexistent/run --port 70000").code == 2);
  CHECK(runCli("scene x.gltf -o y --views").code == 2);     // a value missing
  CHECK(runCli("scene x.gltf -o y --rig dome").code == 2);  // not one of the choices
  CHECK(runCli("fit x -o y --steps 1e3").code == 2);        // not an integer
  CHECK(runCli("fit x -o y --steps -3").code == 2);         // out of range
  CHECK(runCli("graph /nonexistent/run -o y --threshold 2").code == 2);
  CHECK(runCli("bench --ply-scales 0").code == 2);  // a factor out of range, refused before any device work
  CHECK(runCli("bench --ply-scales 2,x").code == 2);
  CHECK(runCli("query /nonexistent/run -o y --view 0 --click 1,2").code == 2);  // nothing to query
  CHECK(runCli("eval /nonexistent/run --fields --graph").code == 2);            // contradicting flags
  CHECK(runCli("render /nonexistent/run -o /tmp/x").code == 2);                 // neither --camera nor --all-test
  const Result missing = runCli("render /nonexistent/run -o /tmp/x --all-test");
  CHECK(missing.code == 1);  // the run is not there: a runtime error
  CHECK(missing.output.find("/nonexistent/run") != std::string::npos);
}

TEST_CASE(
    "docs/cli.md's flag reference is the option tables' (help --markdown), every flag is in its command's help, and its prose states their "
    "defaults",
    "[cli][docs]") {
  const Result md = runCli("help --markdown");
  REQUIRE(md.code == 0);
  std::ifstream f(std::string(SPLATREL_SOURCE_DIR) + "/docs/cli.md");
  const std::string doc((std::istreambuf_iterator<char>(f)), {});
  const std::string marker = "<!-- generated by `splatrel help --markdown`";
  const size_t at = doc.find(marker);
  REQUIRE(at != std::string::npos);
  const size_t body = doc.find("\n\n", at);
  REQUIRE(body != std::string::npos);
  INFO("docs/cli.md's flag reference differs from `splatrel help --markdown`: run tools/update_cli_docs.sh");
  CHECK(doc.substr(body + 2) == md.output);
  // Per command: each flag of its table, with its default; each appears in `CMD --help`.
  std::map<std::string, std::map<std::string, std::string>> defaults;
  std::string cmd;
  const std::regex row(R"re(^\| `(-[-a-z0-9]*)[^`]*` \| (`([^`]*)`|repeatable)? \|)re");
  std::istringstream lines(md.output);
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (line.rfind("### ", 0) == 0) cmd = line.substr(4);
    else if (std::regex_search(line, m, row)) defaults[cmd][m[1]] = m[3];
  }
  CHECK(defaults.size() >= 14);
  for (const auto& [c, flags] : defaults) {
    const Result help = runCli(c + " --help");
    CHECK(help.code == 0);
    for (const auto& [flag, def] : flags) {
      INFO(c << " " << flag);
      CHECK(help.output.find("\n  " + flag + " ") != std::string::npos);
    }
  }
  CHECK(defaults["graph"].at("--threshold") == "0.5");
  CHECK(defaults["som"].at("--max-masks") == "40");
  // The command table's prose: "`--flag ARG` (12: ...)" states a default; numbers must be the table's.
  const std::regex stated(R"re(`(--[a-z0-9-]+)[^`]*` \(([-+0-9.e]+)[:;,)])re");
  std::istringstream prose(doc.substr(0, at));
  int checked = 0;
  for (std::string line; std::getline(prose, line);) {
    std::smatch c;
    if (!std::regex_search(line, c, std::regex(R"re(^\| `([a-z-]+))re"))) continue;
    const auto flags = defaults.find(c[1]);
    if (flags == defaults.end()) continue;
    for (std::sregex_iterator it(line.begin(), line.end(), stated), end; it != end; ++it) {
      const std::string flag = (*it)[1], value = (*it)[2];
      INFO("docs/cli.md, row " << c[1] << ": " << flag << " (" << value << ")");
      REQUIRE(flags->second.count(flag));
      CHECK(std::stod(flags->second.at(flag)) == std::stod(value));
      ++checked;
    }
  }
  CHECK(checked >= 40);
}

TEST_CASE("fit into a RUN with an earlier fit refuses unless --resume or --overwrite, which leaves nothing stale", "[cli][slow]") {
  fs::path dir = splatrel::test::freshTempDir("cli_overwrite");
  fs::path data = tinyScene(dir), run = dir / "run";
  REQUIRE(runCli("fit " + data.string() + " -o " + run.string() + " --steps 20 --log-every 10 --test-every 4 --init-points 200").code == 0);
  REQUIRE(fs::exists(run / "eval.json"));
  const std::string firstPly = [&] {
    std::ifstream f(run / "point_cloud.ply", std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), {});
  }();
  std::ofstream(run / "notes.txt") << "mine";
  // Refused: nothing changes.
  Result r = runCli("fit " + data.string() + " -o " + run.string() + " --steps 10 --test-every 4 --init-points 200");
  INFO(r.output);
  CHECK(r.code == 2);
  CHECK(r.output.find("--overwrite") != std::string::npos);
  CHECK(r.output.find("--resume") != std::string::npos);
  CHECK(runCli("fit " + data.string() + " -o " + run.string() + " --resume --overwrite").code == 2);
  // --overwrite: a new fit, a progress log of its own steps only, no eval.json of the old model, the user's file kept.
  r = runCli("fit " + data.string() + " -o " + run.string() +
             " --overwrite --steps 10 --log-every 10 --no-eval --test-every 4 --init-points 100");
  INFO(r.output);
  REQUIRE(r.code == 0);
  CHECK(r.output.find("kept " + (run / "notes.txt").string()) != std::string::npos);
  CHECK(fs::exists(run / "notes.txt"));
  CHECK_FALSE(fs::exists(run / "eval.json"));
  std::ifstream log(run / "progress.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(log, line)) {
    ++lines;
    CHECK(nlohmann::json::parse(line)["step"].get<int>() <= 10);
  }
  CHECK(lines == 1);
  const nlohmann::json cfg = readJson(run / "config.json");
  CHECK(cfg["steps"] == 10);
  fs::remove_all(dir);
}

TEST_CASE("splat-transform round trip: our PLY through .compressed.ply and .sog loads back and starts a fit with --init-ply",
          "[cli][slow]") {
  const std::string tool = splatrel::test::splatTransform();
  if (tool.empty()) return;
  fs::path dir = splatrel::test::freshTempDir("cli_splat_transform");
  fs::path data = tinyScene(dir);
  Result r = runCli("fit " + data.string() + " -o " + (dir / "run").string() + " --steps 30 --max-gaussians 1500 --no-eval");
  INFO(r.output);
  REQUIRE(r.code == 0);
  const fs::path ply = dir / "run" / "point_cloud.ply";
  const splatrel::GaussianModel original = splatrel::readGaussianPly(ply.string());
  for (const char* format : {"compressed.ply", "sog"}) {
    INFO(format);
    const fs::path packed = dir / (std::string("splat.") + format), back = dir / (std::string("back_") + format + ".ply");
    REQUIRE(splatrel::test::convertSplat(tool, ply, packed));
    // The packed file itself is named, with the command that converts it.
    r = runCli("fit " + data.string() + " -o " + (dir / "refused").string() + " --init-ply " + packed.string() + " --steps 2");
    CHECK(r.code == 1);
    CHECK(r.output.find("splat-transform") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "refused" / "point_cloud.ply"));
    REQUIRE(splatrel::test::convertSplat(tool, packed, back));
    const splatrel::GaussianModel m = splatrel::readGaussianPly(back.string());
    REQUIRE(m.count == original.count);
    // Quantized, reordered: the same cloud within the packing's precision (its mean and extent).
    glm::dvec3 mo(0.0), mb(0.0);
    for (size_t i = 0; i < m.count; ++i)
      for (int k = 0; k < 3; ++k)
        mo[k] += original.group(splatrel::ParamGroup::Means)[3 * i + k], mb[k] += m.group(splatrel::ParamGroup::Means)[3 * i + k];
    CHECK(glm::length(mo - mb) / double(m.count) < 0.01);
    const fs::path run = dir / (std::string("from_") + format);
    r = runCli("fit " + data.string() + " -o " + run.string() + " --init-ply " + back.string() + " --steps 20 --no-eval");
    INFO(r.output);
    REQUIRE(r.code == 0);
    CHECK(r.output.find("initialized " + std::to_string(m.count) + " Gaussians") != std::string::npos);
    CHECK(fs::exists(run / "point_cloud.ply"));
  }
  fs::remove_all(dir);
}
