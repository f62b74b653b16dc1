// splatrel: the command line. Subcommands: fit, render, eval, export, devices, help.
#include <nlohmann/json.hpp>

#include <chrono>
#include <functional>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>

#include "engine/io/dataset.h"
#include "engine/io/image_io.h"
#include "engine/options/option_table.h"
#include "engine/io/ply_io.h"
#include "fields/scene/scene_dataset.h"
#include "engine/train/evaluate.h"
#include "engine/train/fit_preset.h"
#include "engine/train/trainer.h"
#include "fields/relation_field.h"
#include "fields/supervision/supervision_layout.h"
#include "tools/bench_command.h"
#include "tools/cli_args.h"
#include "tools/field_commands.h"
#include "tools/environment.h"
#include "tools/run_files.h"
#include "tools/scene_authoring.h"
#include "tools/graph_commands.h"
#include "tools/report_command.h"
#include "tools/serve_command.h"
#include "tools/supervision_commands.h"

using namespace splatrel;
namespace fs = std::filesystem;
using nlohmann::json;

// Written at build time by cmake/version.cmake (build/version.cpp).
extern const char* const kSplatrelVersion;
extern const char* const kSplatrelCommit;

namespace {
const char* kUsageTemplate = R"(splatrel - relationship fields on Gaussian splats

usage:
  splatrel fit DATA -o RUN [options]     optimize Gaussians on posed images
  splatrel render RUN -o DIR [--camera I | --all-test] [--split train|test]
  splatrel eval RUN                      PSNR / SSIM on the held-out views (table + RUN/eval.json)
  splatrel eval RUN --fields [--relevancy vocabulary|canonical]   relation queries, semantic, instances (RUN/fields_eval.json)
  splatrel eval RUN --graph [graph's options]   the scene graph against the ground truth, 3DSSG recalls (RUN/graph_eval.json)
  splatrel query RUN (--view I | --camera FILE) (--click X,Y | --click-object NAME | --point X,Y,Z)
        --relation TEXT [--role subject|object] [--object TEXT] [--gaussians FILE.ply] -o DIR   relevancy maps
  splatrel graph RUN -o DIR [--vocab DIR | --classes FILE --predicates FILE] [--threshold 0.5 --split]
        3D scene graph: instances, labels, relationships (3DSSG + ConceptGraphs JSON, SVG, labelled PLY)
  splatrel segment RUN "the picture hanging on the wall" -o DIR [--view I ...]   instances by a relation: ids, PLY, masks
  splatrel serve RUN [--port 8080] [--host 127.0.0.1]   the browser viewer: click an object, ask a relation
  splatrel report RUN -o report.html [--include DIR ...]   one self-contained page: metric tables, graphs, pictures
  splatrel export RUN --ply FILE | --splat FILE
  splatrel make-scenes DIR [--studio MODELS_DIR]   write the project's authored glTF scenes (assets/scenes); with
        --studio, only DIR/studio.gltf: a room furnished with the Khronos sample models in MODELS_DIR (../shared/data/gltf)
  splatrel scene SCENE.gltf -o DATASET [--views 100 --size 256x256 --rig auto|hemisphere|orbit|interior|gltf]
        [--noise default|none --seed S --min-visible F --miss-object P --paraphrase P --wrong P
         --split-mask P --merge-mask P --no-teacher]
  splatrel som DATA [--max-masks 40]     Set-of-Mark images + prompt per image (DATA/som)
  splatrel ask DATA --endpoint URL --model NAME [--key-env VAR --answers DIR --redo --no-json-mode
        --timeout S --retries N --backoff S --max-images N --jobs N]   ask a multi-modal LLM (OpenAI-compatible)
  splatrel supervise DATA [--text-encoder hash|table:FILE|http:URL --embedding-model M --answers DIR
        --factor 4 --max-masks 40 -o FILE]   build the relationship store (DATA/relations/store.bin)
  splatrel bench [--gaussians N,N --sizes S,S --steps K]   per-stage ms of a training step
  splatrel bench --fields RUN [--steps K]                  the fields of a fitted run: step with/without channels, host losses, 256x256 map, per-Gaussian relevancy
  splatrel devices                       list Vulkan devices
  splatrel help [CMD]                    this, or one command's usage and flags (also CMD --help)
  splatrel --version                     version, commit, Vulkan devices

DATA: a folder with transforms_train.json (Blender), transforms.json (nerfstudio) or sparse/0 (COLMAP).

fit options (defaults in parentheses):
@FIT_OPTIONS@  --resume                   continue from RUN/checkpoint.bin with RUN/config.json's options (flags given override them)
  --no-eval                  skip the evaluation on held-out views at the end
  --overwrite                replace an earlier fit in RUN (its files and eval results); without it a non-empty RUN is refused
common:
  --device D           Vulkan device: index or name substring (default: first GPU, else lavapipe)
)";

// What `fit` reads from its flags and records in RUN/config.json: the fit's options and the dataset reader's.
std::string usageText() {
  std::string u = kUsageTemplate;
  u.replace(u.find("@FIT_OPTIONS@"), 13, options::usage(fitCommandTable()));
  return u;
}

std::string fmtTime(double s) {
  char b[32];
  int m = int(s) / 60, sec = int(s) % 60;
  std::snprintf(b, sizeof b, "%dm%02ds", m, sec);
  return b;
}

GaussianModel loadRunModel(const std::string& run, int* deg) {
  std::string ply = (fs::path(run) / "point_cloud.ply").string();
  if (!fs::exists(ply)) throw std::runtime_error(ply + ": not found (has the fit finished?)");
  return readGaussianPly(ply, deg);
}

// Prints the table and writes RUN/<file> (eval.json; another resolution's beside it).
void printEval(const EvalResult& r, const std::string& run, const std::string& file = "eval.json") {
  std::printf("%-24s %8s %8s\n", "view", "PSNR", "SSIM");
  for (size_t i = 0; i < r.psnr.size(); ++i)
    if (r.psnr.size() <= 20 || i < 5 || i + 5 >= r.psnr.size())
      std::printf("%-24s %8.2f %8.4f\n", r.names[i].c_str(), r.psnr[i], r.ssim[i]);
    else if (i == 5) std::printf("%-24s\n", "...");
  std::printf("%-24s %8.2f %8.4f   (%zu views, %.1f s)\n", "mean", r.meanPsnr, r.meanSsim, r.psnr.size(), r.seconds);
  json j{{"mean_psnr", r.meanPsnr}, {"mean_ssim", r.meanSsim}, {"views", json::array()}};
  for (size_t i = 0; i < r.psnr.size(); ++i) j["views"].push_back({{"name", r.names[i]}, {"psnr", r.psnr[i]}, {"ssim", r.ssim[i]}});
  writeFileAtomic((fs::path(run) / file).string(), j.dump(2) + "\n");
}

// One line per stage: ms per step; device stages indented under the host stage that waits for them.
void printProfile(const StageProfile& p) {
  if (p.steps == 0) return;
  std::printf("time per step (%d steps, %.1f ms/step):", p.steps, p.hostTotal() / p.steps);
  for (auto& s : p.stages) std::printf(" %s%s %.1f", s.device ? "gpu:" : "", s.name.c_str(), s.ms / p.steps);
  std::printf("\n");
}

// --overwrite: what fit and the commands after it write into RUN goes, so nothing stale stays beside new results;
// anything else there is kept and named.
void clearRunOutputs(const std::string& run) {
  static const std::set<std::string> kFiles = {"config.json", "point_cloud.ply",  "checkpoint.bin",  "progress.jsonl", "profile.json",
                                               "fields.bin",  "fields_eval.json", "graph_eval.json", "eval.json"};
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(run, ec)) {
    const std::string name = e.path().filename().string();
    const bool evalAtScale = name.rfind("eval_downscale", 0) == 0 && e.path().extension() == ".json";
    if (kFiles.count(name) || evalAtScale) fs::remove(e.path());
    else std::printf("--overwrite: kept %s (not written by fit or eval)\n", e.path().c_str());
  }
}

// fit's flags that are not options of the fit (config.json does not record them).
struct FitRunFlags {
  std::string output, device;
  bool resume = false, noEval = false, overwrite = false;
};
const options::Table<FitRunFlags>& fitRunTable() {
  using F = FitRunFlags;
  static const options::Table<F> table = {
      options::text("-o", "output", &F::output, "RUN", "the output folder"),
      options::flag("--resume", "resume", &F::resume,
                    "continue from RUN/checkpoint.bin with RUN/config.json's options (flags given override them)"),
      options::flag("--overwrite", "overwrite", &F::overwrite,
                    "replace an earlier fit in RUN (its files and eval results); without it a non-empty RUN is refused"),
      options::flag("--no-eval", "no_eval", &F::noEval, "skip the evaluation on held-out views at the end"),
      cli::deviceOption(&F::device),
  };
  return table;
}

struct MakeScenesOptions {
  std::string studio;
};
const options::Table<MakeScenesOptions>& makeScenesCommandTable() {
  static const options::Table<MakeScenesOptions> table = {
      options::text("--studio", "studio", &MakeScenesOptions::studio, "MODELS_DIR",
                    "write only the studio, composed from the Khronos sample models in MODELS_DIR (NAME/glTF/NAME.gltf)"),
  };
  return table;
}

struct NoOptions {};
const options::Table<NoOptions>& noOptionsTable() {
  static const options::Table<NoOptions> table = {};
  return table;
}

int cmdFit(int argc, char** argv) {
  const auto& table = fitCommandTable();
  std::set<std::string> valueFlags, switches;
  cli::declareFlags(fitRunTable(), valueFlags, switches);
  cli::declareFlags(table, valueFlags, switches);
  cli::Args a(argc, argv, 2, valueFlags, switches, options::usage(fitRunTable()) + options::usage(table));
  FitRunFlags run_;
  cli::applyFlags(fitRunTable(), a, run_);
  if (a.positional().size() != 1) throw cli::UsageError("fit takes one DATA folder");
  if (run_.output.empty()) throw cli::UsageError("fit needs -o RUN (the output folder)");
  const std::string data = a.positional()[0], run = run_.output;
  const std::string cfgPath = (fs::path(run) / "config.json").string();
  // A RUN with an earlier fit's files is continued (--resume) or replaced (--overwrite), never mixed with new ones.
  if (run_.resume && run_.overwrite) throw cli::UsageError("--resume continues RUN, --overwrite replaces it: give one");
  std::error_code ec;
  if (!run_.resume && fs::is_directory(run, ec) && !fs::is_empty(run, ec) && !run_.overwrite)
    throw cli::UsageError(run + " is not empty (an earlier fit?): --resume continues it, --overwrite replaces what splatrel wrote there");
  // Everything is checked before anything is written: a refused run leaves RUN as it was.
  FitCommandOptions opt;
  const bool resumedConfig = run_.resume && fs::exists(cfgPath);
  if (resumedConfig) options::fromJson(table, readRunConfig(run), opt, cfgPath);
  std::set<std::string> given;  // config keys the flags set: the preset leaves them as they are
  cli::applyFlags(table, a, opt, &given);
  if (opt.fields.enabled) {
    if (given.count("features") && opt.fit.featureChannels != uint32_t(opt.fields.channels))
      throw cli::UsageError("--features " + std::to_string(opt.fit.featureChannels) + " differs from --field-channels " +
                            std::to_string(opt.fields.channels) + ": with --fields the latent takes the feature channels");
    opt.fit.featureChannels = uint32_t(opt.fields.channels);
    // A frozen splat needs no warm-up of the geometry: the fields train from the first step unless told otherwise.
    if (opt.fit.freezeGeometry && !given.count("fields_start") && !(run_.resume && fs::exists(cfgPath))) opt.fields.start = 0;
  }
  if (opt.fit.freezeGeometry && !opt.fields.enabled) throw cli::UsageError("--freeze-geometry trains only the fields: give --fields too");
  // A missing file is a runtime error (exit 1); what the flags say together, a usage error (exit 2).
  if (!opt.fit.initPly.empty() && !fs::is_regular_file(opt.fit.initPly))
    throw std::runtime_error("--init-ply " + opt.fit.initPly + ": not found");
  try {
    validate(opt.fit);
  } catch (const std::runtime_error& e) {
    throw cli::UsageError(e.what());
  }
  opt.dataset.background = opt.fit.background;
  opt.dataset.keepAlpha = opt.fit.randomBackground || opt.fit.learnBackground;  // --learn-background refuses images with alpha
  FitOptions& fo = opt.fit;

  VulkanContext ctx(contextOptions(run_.device));
  std::printf("device: %s\n", ctx.deviceName().c_str());
  Dataset ds = loadDataset(data, opt.dataset);
  std::printf("data: %s (%s), %zu train / %zu test views at %dx%d, %zu points, extent %.3f\n", data.c_str(), ds.format.c_str(),
              ds.train.size(), ds.test.size(), ds.train[0].camera.width, ds.train[0].camera.height, ds.points.size(), ds.extent);
  // The preset reads the images (alpha or not); a resumed run's config already holds what it chose.
  if (!resumedConfig) {
    const ResolvedPreset preset = applyPreset(fo, ds, given);
    std::printf("%s\n", preset.summary.c_str());
    try {
      validate(fo);
    } catch (const std::runtime_error& e) {
      throw cli::UsageError(e.what());
    }
  } else {
    std::printf("preset %s (from %s)\n", fo.preset.c_str(), cfgPath.c_str());
  }
  const RefineSchedule sched = RefineSchedule::of(fo);
  if ((sched.end < fo.refineStop || sched.resetEnd < fo.refineStop) && sched.end > sched.start)
    std::printf("schedule: densification and pruning end at step %d, opacity resets at step %d (none in the last fifth of %d steps)\n",
                sched.end, sched.resetEnd, fo.steps);
  std::unique_ptr<RelationFieldObjective> fields;
  if (opt.fields.enabled) {
    fields = std::make_unique<RelationFieldObjective>(ds, data, opt.fields, fo.seed);
    std::printf(
        "fields: %u latent channels, store %s (%zu images, %zu embeddings, encoder %s), %zu of %zu training views supervised, relation "
        "basis %ld, from step %d\n",
        fo.featureChannels, relationStorePath(data, opt.fields.store).c_str(), fields->store().images(), fields->store().embeddings(),
        fields->store().encoderId().c_str(), fields->supervisedViews(), ds.train.size(), long(fields->decoders().relationBasis.rows()),
        opt.fields.start);
  }
  Trainer t(ctx, ds, fo, run, rasterOptionsFromEnvironment());
  if (fields) t.setFeatureObjective(fields.get());
  // A checkpoint that does not fit these options is refused before config.json changes.
  if (run_.resume) {
    if (t.resume())
      std::printf("resumed from %s at step %d with %zu Gaussians\n", (fs::path(run) / "checkpoint.bin").c_str(), t.step(), t.model().count);
    else std::printf("no checkpoint in %s; starting fresh\n", run.c_str());
  }
  if (run_.overwrite) clearRunOutputs(run);
  if (!fields) fs::remove(fs::path(run) / "fields.bin");  // decoders of an earlier fit would not match these latents
  json cfg = options::toJson(table, opt);
  cfg["data"] = fs::absolute(data).string();
  if (!opt.fit.initPly.empty()) cfg["init_ply"] = fs::absolute(opt.fit.initPly).string();
  if (!opt.fields.store.empty()) cfg["field_store"] = fs::absolute(opt.fields.store).string();
  cfg["device"] = ctx.deviceName();
  writeFileAtomic(cfgPath, cfg.dump(2) + "\n");
  std::printf("initialized %zu Gaussians (cap %zu)\n", t.model().count, fo.maxGaussians);
  if (fo.initRays) std::printf("ray seeds: %zu of %zu drawn pixels matched their neighbour views\n", t.raySeedsKept(), t.raySeedsTried());
  t.run([](const FitProgress& p) {
    std::printf("step %6d/%d | loss %.4f | PSNR %6.2f | gaussians %8zu | device %6.0f MiB | %6.2f it/s | ETA %s%s%s\n", p.step, p.steps,
                p.loss, p.psnr, p.gaussians, p.deviceMiB, p.itPerSec, fmtTime(p.etaSec).c_str(), p.fields.empty() ? "" : " | ",
                p.fields.c_str());
    std::fflush(stdout);
  });
  std::printf("wrote %s (%zu Gaussians) after %.1f s of training\n", (fs::path(run) / "point_cloud.ply").c_str(), t.model().count,
              t.trainSeconds());
  printProfile(t.profile());
  if (fo.learnBackground) {
    // What every later command renders the run over (loadRun): the color the fit learned.
    const glm::vec3 bg = t.background();
    std::printf("learned background: %.4f, %.4f, %.4f\n", bg.x, bg.y, bg.z);
    cfg["learned_background"] = {bg.x, bg.y, bg.z};
    writeFileAtomic(cfgPath, cfg.dump(2) + "\n");
  }
  if (!run_.noEval && !ds.test.empty()) printEval(evaluateViews(ctx, t.exportModel(), fo.shDegree, ds.test, t.background()), run);
  return 0;
}

struct RenderOptions {
  std::string output, split = "test", device;
  int camera = -1;
  bool allTest = false;
};
const options::Table<RenderOptions>& renderCommandTable() {
  using R = RenderOptions;
  static const options::Table<R> table = {
      options::text("-o", "output", &R::output, "DIR", "the output folder (PNGs)"),
      options::number("--camera", "camera", &R::camera, -1, 1e9, "I", "the view of --split to render (-1: none; give it or --all-test)"),
      options::choice("--split", "split", &R::split, {"test", "train"}, "the split --camera counts in"),
      options::flag("--all-test", "all_test", &R::allTest, "every held-out view"),
      cli::deviceOption(&R::device),
  };
  return table;
}

int cmdRender(int argc, char** argv) {
  RenderOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, renderCommandTable(), o);
  if (a.positional().size() != 1 || o.output.empty()) throw cli::UsageError("render takes one RUN and -o DIR");
  if ((o.camera >= 0) == o.allTest) throw cli::UsageError("render needs --camera I or --all-test (one of them)");
  const std::string run = a.positional()[0];
  json cfg = readRunConfig(run);
  int deg = 0;
  GaussianModel m = loadRunModel(run, &deg);
  DatasetOptions dopt = runDatasetOptions(cfg, run);
  const std::string split = o.split;
  Dataset ds = loadDataset(cfg.at("data").get<std::string>(), dopt);
  auto& views = split == "train" ? ds.train : ds.test;
  std::vector<View> chosen;
  if (o.camera >= 0) {
    const long i = o.camera;
    if (i < 0 || size_t(i) >= views.size())
      throw std::runtime_error("--camera " + std::to_string(i) + " is out of range: the " + split + " split has " +
                               std::to_string(views.size()) + " views");
    chosen.push_back(views[size_t(i)]);
  } else {
    if (ds.test.empty())
      throw std::runtime_error(cfg.at("data").get<std::string>() +
                               " has no test views (fit with --test-every N to hold out every Nth image of a nerfstudio or COLMAP dataset; "
                               "Blender datasets hold out transforms_test.json)");
    chosen = ds.test;
  }
  VulkanContext ctx(contextOptions(o.device));
  EvalResult r = evaluateViews(ctx, m, deg, chosen, dopt.background, o.output);
  std::printf("rendered %zu views to %s (mean PSNR %.2f)\n", chosen.size(), o.output.c_str(), r.meanPsnr);
  return 0;
}

struct EvalOptions {
  GraphCommandOptions graph;  // --graph's (--relevancy, --text-encoder and --device serve --fields too)
  bool fields = false, graphProtocol = false;
  int downscale = 0;
  std::string queries;
};
const options::Table<EvalOptions>& evalCommandTable() {
  using E = EvalOptions;
  static const options::Table<E> table =
      options::concat({options::flag("--fields", "fields", &E::fields, "the relation-query protocol (RUN/fields_eval.json)"),
                       options::flag("--graph", "graph", &E::graphProtocol,
                                     "the scene graph against the ground truth (RUN/graph_eval.json); takes graph's flags"),
                       options::number("--downscale", "downscale", &E::downscale, 0, 64, "F",
                                       "PSNR / SSIM at another image downscale than the fit's (RUN/eval_downscaleF.json; 0: the fit's)"),
                       options::text("--queries", "queries", &E::queries, "FILE",
                                     "--graph: also the segmentation queries of FILE (assets/queries/SCENE.json)")},
                      options::lift(graphOptionTable(), &E::graph));
  return table;
}

int cmdEval(int argc, char** argv) {
  EvalOptions o;
  std::set<std::string> given;
  cli::Args a = cli::parseCommandLine(argc, argv, evalCommandTable(), o, &given);
  if (a.positional().size() != 1) throw cli::UsageError("eval takes one RUN");
  const std::string run = a.positional()[0];
  if (o.fields && o.graphProtocol) throw cli::UsageError("give --fields or --graph, not both");
  // What only one protocol reads is refused for the others, so no flag is silently ignored.
  for (const auto& opt : evalCommandTable()) {
    const std::string& k = opt.key;
    if (!given.count(k) || k == "device" || k == "fields" || k == "graph") continue;
    if (k == "downscale") {
      if (o.fields || o.graphProtocol) throw cli::UsageError("--downscale is an option of the color evaluation (no --fields, no --graph)");
    } else if (k == "relevancy" || k == "text_encoder") {
      if (!o.fields && !o.graphProtocol) throw cli::UsageError(opt.flag + " is an option of eval --fields and eval --graph");
    } else if (!o.graphProtocol) {
      throw cli::UsageError(opt.flag + " is an option of eval --graph (graph's flags)");
    }
  }
  if (o.graphProtocol) return evalGraph(run, o.graph, o.queries);
  if (o.fields) return evalFields(run, o.graph.device, o.graph.textEncoder, o.graph.relevancy);
  json cfg = readRunConfig(run);
  int deg = 0;
  GaussianModel m = loadRunModel(run, &deg);
  DatasetOptions dopt = runDatasetOptions(cfg, run);
  // Another resolution than the fit's: how the model holds up zoomed in or out (the 3D filter's case).
  if (o.downscale > 0) dopt.downscale = o.downscale;
  Dataset ds = loadDataset(cfg.at("data").get<std::string>(), dopt);
  if (ds.test.empty()) throw std::runtime_error(cfg.at("data").get<std::string>() + ": no held-out views to evaluate");
  VulkanContext ctx(contextOptions(o.graph.device));
  printEval(evaluateViews(ctx, m, deg, ds.test, dopt.background), run,
            o.downscale > 0 ? "eval_downscale" + std::to_string(dopt.downscale) + ".json" : "eval.json");
  return 0;
}

struct SceneCommandOptions {
  SceneDatasetOptions scene;
  std::string output, device, noise = "default";
};
const options::Table<SceneCommandOptions>& sceneCommandTable() {
  using S = SceneDatasetOptions;
  using options::number;
  static const options::Table<SceneCommandOptions> table = [] {
    const options::Table<TeacherNoise> noise = {
        number("--seed", "seed", &TeacherNoise::seed, 0, 4294967295.0, "S", "the simulated teacher's seed"),
        number("--min-visible", "min_visible", &TeacherNoise::minVisible, 0, 1, "F",
               "relations of objects less visible than this (visible / in-frustum samples) are omitted"),
        number("--miss-object", "miss_object", &TeacherNoise::missObject, 0, 1, "P", "probability that the teacher misses a marked object"),
        number("--paraphrase", "paraphrase", &TeacherNoise::paraphrase, 0, 1, "P", "probability that a predicate is replaced by a synonym"),
        number("--wrong", "wrong", &TeacherNoise::wrong, 0, 1, "P", "probability that a predicate is replaced by an unrelated one"),
        number("--split-mask", "split_mask", &TeacherNoise::splitMask, 0, 1, "P", "probability that a mask is split in two"),
        number("--merge-mask", "merge_mask", &TeacherNoise::mergeMask, 0, 1, "P",
               "probability that a mask is merged with a touching neighbour"),
    };
    const options::Table<S> scene = {
        number("--views", "views", &S::views, 1, 100000, "N", "views to render (gltf rig: ignored)"),
        options::custom<S>(
            "--size", "size", "WxH", "image size",
            [](S& o, const std::string& sz) {
              const auto x = sz.find('x');
              size_t p1 = 0, p2 = 0;
              int w = 0, h = 0;
              try {
                if (x == std::string::npos) throw std::invalid_argument("no x");
                w = std::stoi(sz.substr(0, x), &p1);
                h = std::stoi(sz.substr(x + 1), &p2);
              } catch (const std::exception&) {
                throw std::runtime_error("flag --size expects WxH, got '" + sz + "'");
              }
              if (p1 != x || p2 != sz.size() - x - 1 || w < 8 || h < 8 || w > 8192 || h > 8192)
                throw std::runtime_error("flag --size expects WxH with sides in 8..8192, got '" + sz + "'");
              o.width = w, o.height = h;
            },
            [](const S& o) { return std::to_string(o.width) + "x" + std::to_string(o.height); }),
        options::choice("--rig", "rig", &S::rig, {"auto", "hemisphere", "orbit", "interior", "gltf"},
                        "auto: interior when the scene encloses its center, else hemisphere; gltf: the file's cameras"),
        number("--fov", "fov", &S::fovDeg, 1, 179, "DEG", "horizontal field of view"),
        number("--distance", "distance", &S::distance, 0.01, 1000, "R", "hemisphere and orbit rigs: camera distance in bounding radii"),
        options::unset("--no-teacher", "teacher", &S::teacher, "no simulated teacher (masks/, answers/, teacher.json)"),
    };
    using C = SceneCommandOptions;
    return options::concat(
        {options::text("-o", "output", &C::output, "DATASET", "the output folder"),
         options::custom<C>(
             "--noise", "noise", "default|none", "the simulated teacher's noise (none: a perfect teacher); the rate flags override it",
             [](C& o, const std::string& v) {
               if (v != "default" && v != "none") throw std::runtime_error("flag --noise expects default or none, got '" + v + "'");
               o.noise = v;
               o.scene.noise = v == "none" ? TeacherNoise::none() : TeacherNoise{};
             },
             [](const C& o) { return o.noise; })},
        options::concat(options::lift(options::lift(noise, &S::noise), &C::scene),
                        options::concat(options::lift(scene, &C::scene), {cli::deviceOption(&C::device)})));
  }();
  return table;
}

int cmdScene(int argc, char** argv) {
  SceneCommandOptions c;
  cli::Args a = cli::parseCommandLine(argc, argv, sceneCommandTable(), c);
  if (a.positional().size() != 1 || c.output.empty()) throw cli::UsageError("scene takes one SCENE.gltf and -o DATASET");
  SceneDatasetOptions& o = c.scene;
  if (o.noise.paraphrase + o.noise.wrong > 1.0f) throw cli::UsageError("--paraphrase + --wrong must not exceed 1");
  SceneMesh scene = loadGltfScene(a.positional()[0]);
  for (const auto& w : scene.warnings) std::fprintf(stderr, "warning: %s: %s\n", a.positional()[0].c_str(), w.c_str());
  VulkanContext ctx(contextOptions(c.device));
  auto t0 = std::chrono::steady_clock::now();
  SceneCoverage cov;
  int n = writeSceneDataset(ctx, scene, o, c.output, &cov);
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("wrote %d views (%s rig) of %zu objects (%zu triangles) at %dx%d to %s in %.1f s\n", n, cov.rig.c_str(), scene.objects.size(),
              scene.triangles.size(), o.width, o.height, c.output.c_str(), secs);
  int fewest = -1;
  for (int id : objectsOfInterest(scene)) {
    const int k = cov.viewsPerObject[size_t(id) - 1];
    if (fewest < 0 || k < cov.viewsPerObject[size_t(fewest) - 1]) fewest = id;
  }
  if (fewest > 0)
    std::printf("coverage: the least seen object of interest, %s, is in %d views (DATASET/coverage.json)\n",
                scene.objects[size_t(fewest) - 1].name.c_str(), cov.viewsPerObject[size_t(fewest) - 1]);
  for (int id : cov.unseen)
    std::fprintf(stderr, "warning: no view shows 16 pixels of %s (object %d): try more --views, a larger --size or another --rig\n",
                 scene.objects[size_t(id) - 1].name.c_str(), id);
  return 0;
}

struct ExportOptions {
  std::string ply, splat;
};
const options::Table<ExportOptions>& exportCommandTable() {
  static const options::Table<ExportOptions> table = {
      options::text("--ply", "ply", &ExportOptions::ply, "FILE", "a 3DGS PLY (SuperSplat, gsplat, nerfstudio, splat-transform read it)"),
      options::text("--splat", "splat", &ExportOptions::splat, "FILE", "antimatter15's .splat (32 bytes per Gaussian, no SH)"),
  };
  return table;
}

int cmdExport(int argc, char** argv) {
  ExportOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, exportCommandTable(), o);
  if (a.positional().size() != 1 || (o.ply.empty() && o.splat.empty()))
    throw cli::UsageError("export takes one RUN and --ply FILE and/or --splat FILE");
  int deg = 0;
  GaussianModel m = loadRunModel(a.positional()[0], &deg);
  if (!o.ply.empty()) writeGaussianPly(o.ply, m, deg);
  if (!o.splat.empty()) writeSplatFile(o.splat, m);
  std::printf("exported %zu Gaussians\n", m.count);
  return 0;
}
}  // namespace

namespace {
int dispatch(const std::string& cmd, int argc, char** argv) {
  if (cmd == "fit") return cmdFit(argc, argv);
  if (cmd == "render") return cmdRender(argc, argv);
  if (cmd == "eval") return cmdEval(argc, argv);
  if (cmd == "query") return cmdQuery(argc, argv);
  if (cmd == "graph") return cmdGraph(argc, argv);
  if (cmd == "segment") return cmdSegment(argc, argv);
  if (cmd == "report") return cmdReport(argc, argv);
  if (cmd == "serve") return cmdServe(argc, argv);
  if (cmd == "export") return cmdExport(argc, argv);
  if (cmd == "scene") return cmdScene(argc, argv);
  if (cmd == "make-scenes") {
    MakeScenesOptions o;
    cli::Args a = cli::parseCommandLine(argc, argv, makeScenesCommandTable(), o);
    if (a.positional().size() != 1) throw cli::UsageError("make-scenes takes one output DIR");
    if (!o.studio.empty()) {  // third-party models: the studio only, never into assets/ (tests and benches write it)
      std::printf("wrote %s\n", writeStudio(a.positional()[0], o.studio).c_str());
      return 0;
    }
    for (const auto& p : writeAuthoredScenes(a.positional()[0])) std::printf("wrote %s\n", p.c_str());
    return 0;
  }
  if (cmd == "bench") return runBench(argc, argv);
  if (cmd == "som") return cmdSom(argc, argv);
  if (cmd == "ask") return cmdAsk(argc, argv);
  if (cmd == "supervise") return cmdSupervise(argc, argv);
  if (cmd == "devices") {
    NoOptions none;
    cli::Args a = cli::parseCommandLine(argc, argv, noOptionsTable(), none);
    if (!a.positional().empty()) throw cli::UsageError("devices takes no arguments");
    for (auto& d : VulkanContext::listDevices()) std::printf("%s\n", d.c_str());
    return 0;
  }
  return -1;  // not a command
}

// Every command's flags from its option table, for docs/cli.md (`splatrel help --markdown`).
struct CommandEntry {
  const char* name;
  std::function<cli::CommandFlags()> flags;
};
const std::vector<CommandEntry>& commandEntries() {
  static const std::vector<CommandEntry> entries = {
      {"fit",
       [] {
         struct FitCli {
           FitRunFlags run;
           FitCommandOptions fit;
         };
         return cli::commandFlags(
             options::concat(options::lift(fitRunTable(), &FitCli::run), options::lift(fitCommandTable(), &FitCli::fit)));
       }},
      {"render", [] { return cli::commandFlags(renderCommandTable()); }},
      {"eval", [] { return cli::commandFlags(evalCommandTable()); }},
      {"query", queryCommandFlags},
      {"graph", graphCommandFlags},
      {"segment", segmentCommandFlags},
      {"serve", serveCommandFlags},
      {"report", reportCommandFlags},
      {"export", [] { return cli::commandFlags(exportCommandTable()); }},
      {"scene", [] { return cli::commandFlags(sceneCommandTable()); }},
      {"som", somCommandFlags},
      {"ask", askCommandFlags},
      {"supervise", superviseCommandFlags},
      {"bench", benchCommandFlags},
      {"make-scenes", [] { return cli::commandFlags(makeScenesCommandTable()); }},
      {"devices", [] { return cli::commandFlags(noOptionsTable()); }},
  };
  return entries;
}

// The command's lines of the usage text.
std::string usageLinesOf(const std::string& cmd) {
  const std::string u = usageText();
  std::string out;
  bool in = false;
  for (size_t a = 0; a < u.size();) {
    const size_t b = std::min(u.find('\n', a), u.size());
    const std::string line = u.substr(a, b - a);
    if (line.rfind("  splatrel ", 0) == 0) in = line.rfind("  splatrel " + cmd + " ", 0) == 0 || line == "  splatrel " + cmd;
    else if (line.rfind("        ", 0) != 0) in = false;
    if (in) out += line + "\n";
    a = b + 1;
  }
  return out;
}

// `splatrel help CMD` / `CMD --help`: the command's lines of the usage, then every flag its parser accepts with
// its default and help (from the command's option table).
void printCommandHelp(const std::string& cmd, const cli::HelpRequested& h) {
  std::string out = "usage:\n" + usageLinesOf(cmd);
  out += h.flagLines.empty() ? "\n(no flags)\n" : "\nflags (defaults in parentheses):\n" + h.flagLines;
  std::fputs(out.c_str(), stdout);
}

// docs/cli.md's flag reference: one section per command, a table of its flags (tests/test_docs.cpp checks that
// the file holds exactly this).
std::string markdownReference() {
  std::string out;
  for (const auto& e : commandEntries()) {
    std::string usage = usageLinesOf(e.name);
    out += "### " + std::string(e.name) + "\n\n```\n" + usage + "```\n\n" + e.flags().markdown + "\n";
  }
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(usageText().c_str(), stderr);
    return 2;
  }
  std::string cmd = argv[1];
  try {
    if (cmd == "--version" || cmd == "version") {
      std::printf("splatrel %s (commit %s)\n", kSplatrelVersion, kSplatrelCommit);
      for (auto& d : VulkanContext::listDevices()) std::printf("vulkan device: %s\n", d.c_str());
      return 0;
    }
    if (cmd == "help" || cmd == "--help" || cmd == "-h") {
      if (argc == 3 && std::string(argv[2]) == "--markdown") {
        std::fputs(markdownReference().c_str(), stdout);
        return 0;
      }
      if (argc < 3) {
        std::fputs(usageText().c_str(), stdout);
        return 0;
      }
      const std::string of = argv[2];
      char help[] = "--help";
      char* args[] = {argv[0], argv[2], help, nullptr};
      try {
        if (dispatch(of, 3, args) == -1) {
          std::fprintf(stderr, "splatrel help: no command '%s' (splatrel help lists them)\n", of.c_str());
          return 2;
        }
      } catch (const cli::HelpRequested& h) {
        printCommandHelp(of, h);
      }
      return 0;
    }
    const int rc = dispatch(cmd, argc, argv);
    if (rc != -1) return rc;
    std::fprintf(stderr, "splatrel: unknown command '%s' (splatrel help lists the commands)\n", cmd.c_str());
    return 2;
  } catch (const cli::HelpRequested& h) {
    printCommandHelp(cmd, h);
    return 0;
  } catch (const cli::UsageError& e) {
    std::fprintf(stderr, "splatrel %s: %s\n(splatrel help %s shows its usage)\n", cmd.c_str(), e.what(), cmd.c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "splatrel %s: error: %s\n", cmd.c_str(), e.what());
    return 1;
  }
}
