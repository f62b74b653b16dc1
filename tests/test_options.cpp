// The option tables: one definition drives the flags, the usage text and the config both ways.
#include <catch2/catch.hpp>

#include "engine/train/fit_options.h"
#include "engine/train/fit_preset.h"

using namespace splatrel;

TEST_CASE("fit options: flags set fields, the config round-trips, bad values name the flag or key", "[options]") {
  const auto& table = fitOptionTable();
  FitOptions o;
  auto set = [&](const std::string& flag, const std::string& v) {
    for (const auto& opt : table)
      if (opt.flag == flag) return opt.set(o, v);
    FAIL("no option " << flag);
  };
  set("--steps", "1234");
  set("--background", "0.5,0.25,0");
  set("--init", "random");
  set("--lr-opacity", "0.03");
  set("--max-gaussians", "77");
  CHECK(o.steps == 1234);
  CHECK(o.background == glm::vec3(0.5f, 0.25f, 0.0f));
  CHECK(o.init == "random");
  CHECK(o.lr.opacity == 0.03);
  CHECK(o.maxGaussians == 77);
  CHECK_THROWS_WITH(set("--steps", "12x"), "flag --steps expects an integer, got '12x'");
  CHECK_THROWS_WITH(set("--sh-degree", "4"), "flag --sh-degree must be in [0, 3], got 4");
  CHECK_THROWS_WITH(set("--ssim-lambda", "inf"), Catch::Contains("flag --ssim-lambda must be in [0, 1]"));
  CHECK_THROWS_WITH(set("--background", "red"), Catch::Contains("expects white, black or R,G,B"));
  CHECK(o.steps == 1234);  // a refused value leaves the field alone

  nlohmann::json j = options::toJson(table, o);
  for (const auto& opt : table) CHECK(j.contains(opt.key));  // every option is recorded
  FitOptions back;
  options::fromJson(table, j, back, "RUN/config.json");
  CHECK(options::toJson(table, back) == j);
  // Keys a config lacks keep their defaults; wrong types and ranges name the file and the key.
  FitOptions partial;
  options::fromJson(table, nlohmann::json{{"steps", 10}}, partial, "c.json");
  CHECK(partial.steps == 10);
  CHECK(partial.shDegree == FitOptions{}.shDegree);
  CHECK_THROWS_WITH(options::fromJson(table, nlohmann::json{{"steps", "ten"}}, partial, "c.json"), "c.json: \"steps\" must be a number");
  CHECK_THROWS_WITH(options::fromJson(table, nlohmann::json{{"steps", 2.5}}, partial, "c.json"), "c.json: \"steps\" must be an integer");
  CHECK_THROWS_WITH(options::fromJson(table, nlohmann::json{{"background", {1, 1}}}, partial, "c.json"), Catch::Contains("\"background\""));
  CHECK_THROWS_WITH(options::fromJson(table, nlohmann::json::array(), partial, "c.json"), "c.json: expected a JSON object");

  // The usage text shows each flag once with the struct's default.
  std::string u = options::usage(table);
  CHECK(u.find("--steps N") != std::string::npos);
  CHECK(u.find("(7000)") != std::string::npos);
  CHECK(u.find("(0.0002)") != std::string::npos);
  for (const auto& opt : table) CHECK(u.find(opt.flag + " ") != std::string::npos);

  // validate() applies the same ranges to options built in code.
  FitOptions bad;
  bad.steps = 0;
  CHECK_THROWS_WITH(validate(bad), Catch::Contains("(flag --steps)"));
  CHECK_NOTHROW(validate(FitOptions{}));
  FitOptions absMcmc;
  absMcmc.absgrad = true;
  CHECK_NOTHROW(validate(absMcmc));
  absMcmc.strategy = "mcmc";
  CHECK_THROWS_WITH(validate(absMcmc), Catch::Contains("--absgrad"));
}

TEST_CASE("fit preset: opaque photos get the capture set, images with alpha the classic one, given flags stay", "[options]") {
  auto views = [](int n, int w, int h, bool alpha) {
    Dataset ds;
    ds.format = "colmap";
    for (int i = 0; i < n; ++i) {
      View v;
      v.camera.width = w;
      v.camera.height = h;
      v.alphaChannel = alpha;
      ds.train.push_back(v);
    }
    return ds;
  };
  const Dataset photos = views(62, 320, 180, false), renders = views(62, 320, 180, true);
  // beer at downscale 4: 3.57M training pixels, one Gaussian per 36 rounded up to 10k
  CHECK(captureBudget(photos) == 100000);
  CHECK(captureBudget(views(62, 160, 90, false)) == 30000);
  CHECK(captureBudget(views(1, 2, 2, false)) == 10000);
  CHECK(captureBudget(views(400, 1920, 1080, false)) == FitOptions{}.maxGaussians);

  FitOptions o;
  ResolvedPreset p = applyPreset(o, photos, {});
  CHECK(p.name == "capture");
  CHECK(o.preset == "capture");
  CHECK(o.strategy == "mcmc");
  CHECK(o.mcmcGrowth == 0.2);
  CHECK(o.shInterval == 500);
  CHECK(o.learnBackground);
  CHECK(o.maxGaussians == 100000);
  CHECK_THAT(p.summary, Catch::Contains("(opaque images, colmap)") && Catch::Contains("learned background") && Catch::Contains("100,000") &&
                            Catch::Contains("--preset classic"));
  validate(o);

  // Images with alpha: nothing changes.
  FitOptions c, untouched;
  p = applyPreset(c, renders, {});
  CHECK(p.name == "classic");
  CHECK(c.strategy == untouched.strategy);
  CHECK(c.shInterval == untouched.shInterval);
  CHECK(c.maxGaussians == untouched.maxGaussians);
  CHECK(!c.learnBackground);
  // --preset classic on photos: nothing changes either.
  FitOptions k;
  k.preset = "classic";
  CHECK(applyPreset(k, photos, {}).name == "classic");
  CHECK(k.strategy == "default");

  // What the user gave is kept: the preset fills in the rest.
  FitOptions g;
  g.maxGaussians = 12345;
  g.randomBackground = true;
  p = applyPreset(g, photos, {"max_gaussians", "random_background"});
  CHECK(g.strategy == "mcmc");
  CHECK(g.maxGaussians == 12345);
  CHECK(!g.learnBackground);  // a random background was asked for
  CHECK_THAT(p.summary, Catch::Contains("random background"));
  validate(g);
  // --absgrad is the default strategy's: the preset keeps that strategy.
  FitOptions a;
  a.absgrad = true;
  applyPreset(a, photos, {"absgrad"});
  CHECK(a.strategy == "default");
  CHECK(a.maxGaussians == FitOptions{}.maxGaussians);
  validate(a);
  // A splat from --init-ply keeps the default strategy and its cap.
  FitOptions ip;
  ip.initPly = "/some/splat.ply";
  applyPreset(ip, photos, {"init_ply"});
  CHECK(ip.strategy == "default");
  CHECK(ip.maxGaussians == FitOptions{}.maxGaussians);
  CHECK(ip.learnBackground);
  // Forced capture on images with alpha: no learned background (their see-through pixels show --background).
  FitOptions f;
  f.preset = "capture";
  applyPreset(f, renders, {"preset"});
  CHECK(f.strategy == "mcmc");
  CHECK(!f.learnBackground);
}
