#include "tools/report_command.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <unistd.h>

#include "engine/io/base64.h"
#include "engine/io/dataset.h"
#include "engine/io/image_io.h"
#include "engine/io/json_file.h"
#include "engine/train/evaluate.h"
#include "engine/vulkan/vulkan_context.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tools/cli_args.h"
#include "tools/environment.h"
#include "tools/run_files.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
std::string esc(const std::string& s);
// Beside a predicted graph's drawing: per instance its kept edges as subject ("standing on 3 table 0.71") and how
// many name it as object; what a planner reads out of scene_graph.json, one row per object.
std::string edgesPerObject(const json& sg) {
  if (!sg.contains("nodes") || !sg.contains("edges")) return "";
  std::map<int, std::string> label;
  for (const auto& n : sg["nodes"]) label[n.value("id", 0)] = n.value("class", std::string());
  std::map<int, std::vector<std::string>> out;
  std::map<int, int> in;
  for (const auto& e : sg["edges"]) {
    const int s = e.value("object1", 0), o = e.value("object2", 0);
    char score[32];
    std::snprintf(score, sizeof score, "%.2f", e.value("score", 0.0));
    out[s].push_back(e.value("object_relation", std::string()) + " " + std::to_string(o) + " " + label[o] + " (" + score + ")");
    in[o]++;
  }
  std::ostringstream h;
  h << "<table><tr><th>instance</th><th>class</th><th>Gaussians</th><th>edges as subject</th><th>as object</th></tr>\n";
  for (const auto& n : sg["nodes"]) {
    const int id = n.value("id", 0);
    std::string list;
    for (const auto& x : out[id]) list += (list.empty() ? "" : "; ") + x;
    h << "<tr><td>" << id << "</td><td class=\"t\">" << esc(label[id]) << "</td><td>" << n.value("gaussians", 0) << "</td><td class=\"t\">"
      << (list.empty() ? "-" : esc(list)) << "</td><td>" << in[id] << "</td></tr>\n";
  }
  h << "</table>\n";
  return h.str();
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

std::string num(double v, int digits = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// Inline picture bytes as a figure at its own size (up to the page width; a click shows it whole, scrolling).
std::string figureBytes(const std::string& bytes, const std::string& mime, const std::string& caption) {
  return "<figure><div class=\"pic\"><img src=\"data:" + mime + ";base64," + base64Encode(bytes) + "\" alt=\"" + esc(caption) +
         "\" title=\"click: full size\" onclick=\"this.parentNode.classList.toggle('full')\"></div><figcaption>" + esc(caption) +
         "</figcaption></figure>\n";
}

// An image file as an inline <img> (PNG or SVG), with a caption.
std::string figure(const fs::path& p, const std::string& caption) {
  return figureBytes(readFileBytes(p.string()), p.extension() == ".svg" ? "image/svg+xml" : "image/png", caption);
}

json readJsonIf(const fs::path& p) { return fs::exists(p) ? readJsonFile(p.string()) : json(nullptr); }

double getNum(const json& j, std::initializer_list<const char*> path) {
  const json* x = &j;
  for (const char* k : path) {
    if (!x->is_object() || !x->contains(k)) return 0.0;
    x = &(*x)[k];
  }
  return x->is_number() ? x->get<double>() : 0.0;
}
// A path as the page shows it: relative to the page's folder, never the machine's absolute path.
std::string pagePath(const fs::path& p, const fs::path& pageDir) {
  std::error_code ec;
  const fs::path r = fs::relative(fs::absolute(p), fs::absolute(pageDir.empty() ? fs::path(".") : pageDir), ec);
  return ec || r.empty() ? p.filename().string() : r.string();
}

// A line chart of one series as inline SVG (steps on x).
std::string lineChart(const std::vector<std::pair<double, double>>& pts, const std::string& title, const std::string& unit) {
  if (pts.size() < 2) return "";
  double x0 = pts.front().first, x1 = pts.back().first, y0 = pts[0].second, y1 = pts[0].second;
  for (const auto& [x, y] : pts) y0 = std::min(y0, y), y1 = std::max(y1, y);
  if (y1 - y0 < 1e-9) y1 = y0 + 1;
  const double W = 520, H = 180, L = 56, B = 28, T = 22;
  auto px = [&](double x) { return L + (x - x0) / std::max(1e-9, x1 - x0) * (W - L - 10); };
  auto py = [&](double y) { return T + (1 - (y - y0) / (y1 - y0)) * (H - T - B); };
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" class=\"chart\">"
    << "<text x=\"" << L << "\" y=\"14\" font-size=\"13\">" << esc(title) << "</text>"
    << "<line x1=\"" << L << "\" y1=\"" << H - B << "\" x2=\"" << W - 10 << "\" y2=\"" << H - B << "\" stroke=\"#999\"/>"
    << "<line x1=\"" << L << "\" y1=\"" << T << "\" x2=\"" << L << "\" y2=\"" << H - B << "\" stroke=\"#999\"/>";
  for (double v : {y0, (y0 + y1) / 2, y1})
    o << "<text x=\"" << L - 4 << "\" y=\"" << py(v) + 4 << "\" font-size=\"11\" text-anchor=\"end\">" << num(v, v > 10 ? 1 : 3)
      << "</text>";
  for (double v : {x0, (x0 + x1) / 2, x1})
    o << "<text x=\"" << px(v) << "\" y=\"" << H - 10 << "\" font-size=\"11\" text-anchor=\"middle\">" << long(v) << "</text>";
  o << "<polyline fill=\"none\" stroke=\"#1f6fb4\" stroke-width=\"1.5\" points=\"";
  for (const auto& [x, y] : pts) o << num(px(x), 1) << "," << num(py(y), 1) << " ";
  o << "\"/><text x=\"" << W - 10 << "\" y=\"14\" font-size=\"11\" text-anchor=\"end\" fill=\"#555\">x: step"
    << (unit.empty() ? "" : ", y: " + unit) << "</text></svg>";
  return o.str();
}

// The fit as run: its command line (the options that differ from the defaults), curves, timings.
void trainingSection(std::ostringstream& h, const RunFiles& rf, const std::string& run, const fs::path& pageDir) {
  h << "<h2>Training</h2>\n";
  const json defaults = options::toJson(fitCommandTable(), FitCommandOptions{});
  std::string cmd = "splatrel fit " + pagePath(rf.dataDir, pageDir) + " -o " + pagePath(run, pageDir);
  for (const auto& o : fitCommandTable()) {
    if (!rf.config.contains(o.key) || !defaults.contains(o.key) || rf.config[o.key] == defaults[o.key]) continue;
    const json& v = rf.config[o.key];
    if (o.isSwitch()) cmd += v == true ? " " + o.flag : "";
    else cmd += " " + o.flag + " " + (v.is_string() ? v.get<std::string>() : v.dump());
  }
  h << "<p><code>" << esc(cmd) << "</code>" << (rf.config.contains("device") ? " on " + esc(rf.config["device"].get<std::string>()) : "")
    << "</p>\n";
  std::vector<std::pair<double, double>> loss, psnr;
  double elapsed = 0;
  std::ifstream log(fs::path(run) / "progress.jsonl");
  std::string line;
  while (std::getline(log, line)) {
    const json j = json::parse(line, nullptr, false);
    if (!j.is_object() || !j.contains("step") || !j["step"].is_number()) continue;
    const double st = j["step"].get<double>();
    if (j.contains("loss") && j["loss"].is_number()) loss.push_back({st, j["loss"].get<double>()});
    if (j.contains("psnr") && j["psnr"].is_number()) psnr.push_back({st, j["psnr"].get<double>()});
    if (j.contains("elapsed_s") && j["elapsed_s"].is_number()) elapsed = j["elapsed_s"].get<double>();
  }
  if (loss.size() >= 2)
    h << "<div>" << lineChart(loss, "training loss (L1 + SSIM term, the logged step's view)", "")
      << lineChart(psnr, "training PSNR (dB)", "dB") << "</div>\n";
  else h << "<p class=\"miss\">progress.jsonl: fewer than two logged steps</p>\n";
  const json prof = readJsonIf(fs::path(run) / "profile.json");
  if (prof.is_object()) {
    h << "<p>" << num(elapsed, 1) << " s of training, " << num(getNum(prof, {"ms_per_step"}), 1) << " ms per step over "
      << prof.value("steps", 0)
      << " steps; per stage (ms per step):</p>\n<table><tr><th>stage</th><th>clock</th><th>ms per step</th></tr>\n";
    for (const auto& st : prof.value("stages", json::array()))
      h << "<tr><td>" << esc(st.value("stage", std::string())) << "</td><td>" << esc(st.value("clock", std::string())) << "</td><td>"
        << num(st.value("ms_per_step", 0.0), 2) << "</td></tr>\n";
    h << "</table>\n";
  }
}

// Up to four held-out views: the render beside its photo.
void heldOutSection(std::ostringstream& h, const RunFiles& rf, const std::string& device) {
  Dataset ds = loadDataset(rf.dataDir, rf.dataset);
  if (ds.test.empty()) return;
  std::vector<View> views;
  for (size_t k = 0; k < ds.test.size() && views.size() < 4; k += std::max<size_t>(1, ds.test.size() / 4)) views.push_back(ds.test[k]);
  VulkanContext ctx(contextOptions(device));
  const fs::path tmp = fs::temp_directory_path() / ("splatrel_report_" + std::to_string(::getpid()));
  const EvalResult r = evaluateViews(ctx, rf.model, rf.shDegree, views, rf.dataset.background, tmp.string());
  h << "<h2>Held-out views: render | photo</h2>\n";
  for (size_t i = 0; i < views.size(); ++i) {
    std::vector<fs::path> pngs;
    for (const auto& e : fs::directory_iterator(tmp)) pngs.push_back(e.path());
    std::sort(pngs.begin(), pngs.end());
    if (i >= pngs.size()) break;
    const Image render = loadImage(pngs[i].string());
    const Image& photo = views[i].rgb;
    Image strip{render.width * 2 + 4, render.height, 3, std::vector<float>(size_t(render.width * 2 + 4) * render.height * 3, 1.0f)};
    for (int y = 0; y < render.height; ++y)
      for (int x = 0; x < render.width; ++x)
        for (int c = 0; c < 3; ++c) {
          strip.at(x, y, c) = render.at(x, y, c % render.channels);
          if (x < photo.width && y < photo.height) strip.at(render.width + 4 + x, y, c) = photo.at(x, y, c % photo.channels);
        }
    const fs::path png = tmp / "strip.png";
    savePng(png.string(), strip);
    h << figureBytes(readFileBytes(png.string()), "image/png",
                     fs::path(views[i].imagePath).filename().string() + ": PSNR " + num(r.psnr[i], 2) + " dB, SSIM " + num(r.ssim[i], 3));
    fs::remove(png);
  }
  fs::remove_all(tmp);
}

}  // namespace

namespace {
struct ReportOptions {
  std::string output, device;
  std::vector<std::string> include;
};
const options::Table<ReportOptions>& reportCommandTable() {
  using R = ReportOptions;
  static const options::Table<R> table = {
      options::text("-o", "output", &R::output, "FILE.html", "the page"),
      options::list("--include", "include", &R::include, "DIR",
                    "a query, graph, segment or render output folder whose pictures the page shows"),
      cli::deviceOption(&R::device),
  };
  return table;
}
}  // namespace

cli::CommandFlags reportCommandFlags() { return cli::commandFlags(reportCommandTable()); }

namespace {
// The relation-query protocol's table (RUN/fields_eval.json), or how to run it.
void relationQuerySection(std::ostringstream& h, const json& fe, const std::function<void(const std::string&, const std::string&)>& missing,
                          const std::string& how) {
  h << "<h2>Relation queries (held-out views)</h2>\n";
  if (fe.is_null()) {
    missing("fields_eval.json", how);
    return;
  }
  h << "<table><tr><th>predicate</th><th>queries</th><th>hit@1</th><th>IoU</th><th>precision</th><th>recall</th><th>chance</th></tr>\n";
  const json& rq = fe["relation_queries"];
  auto row = [&](const std::string& name, const json& r) {
    h << "<tr><td>" << esc(name) << "</td><td>" << r.value("queries", 0) << "</td><td>" << num(r.value("hit_at_1", 0.0)) << "</td><td>"
      << num(r.value("iou", 0.0)) << "</td><td>" << num(r.value("precision", 0.0)) << "</td><td>" << num(r.value("recall", 0.0))
      << "</td><td>" << num(r.value("chance_hit_at_1", 0.0)) << "</td></tr>\n";
  };
  if (rq.contains("per_predicate"))
    for (const auto& [p, r] : rq["per_predicate"].items()) row(p, r);
  if (rq.contains("overall")) row("overall", rq["overall"]);
  h << "</table>\n<p>Rule: " << esc(fe["protocol"].value("relevancy", std::string("?"))) << "; instance ARI "
    << num(getNum(fe, {"instance", "adjusted_rand_index"})) << ", semantic top-1 " << num(getNum(fe, {"semantic", "top1"})) << ".</p>\n";
}

// The scene-graph protocol's tables (RUN/graph_eval.json): the field beside the baselines, per predicate, the
// segmentation queries; or how to run it.
void sceneGraphSection(std::ostringstream& h, const json& ge, const std::function<void(const std::string&, const std::string&)>& missing,
                       const std::string& how) {
  h << "<h2>Scene graph (3DSSG protocol)</h2>\n";
  if (ge.is_null()) {
    missing("graph_eval.json", how);
    return;
  }
  h << "<table><tr><th>graph (same instances)</th><th>object R@5</th><th>object R@10</th><th>predicate R@3</th><th>predicate R@5</th>"
       "<th>relationship R@50</th><th>relationship R@100</th><th>edge precision</th><th>edge ratio</th></tr>\n";
  for (const auto& [key, name] : std::vector<std::pair<std::string, std::string>>{{"field", "relationship field"},
                                                                                  {"field_fused", "field + views (fused)"},
                                                                                  {"baseline_single_view", "2D baseline, one view"},
                                                                                  {"baseline_vote", "2D baseline, vote of views"}}) {
    if (!ge.contains(key)) continue;
    const json& r = ge[key];
    h << "<tr><td>" << name << "</td>";
    for (const char* k : {"object_r5", "object_r10", "predicate_r3", "predicate_r5", "relationship_r50", "relationship_r100",
                          "edge_precision", "edge_ratio"})
      h << "<td>" << num(r.value(k, 0.0)) << "</td>";
    h << "</tr>\n";
  }
  h << "</table>\n<p>" << getNum(ge, {"objects", "matched"}) << " of " << getNum(ge, {"objects", "observable"})
    << " observable objects matched to an instance; " << ge.value("instances", 0) << " instances ("
    << num(getNum(ge, {"instance_ratio"}), 2) << " x the observable objects); " << getNum(ge, {"edges", "kept"}) << " edges kept ("
    << esc(ge.contains("edges") ? ge["edges"].value("rule", std::string("threshold")) : std::string("threshold")) << " rule, threshold "
    << num(getNum(ge, {"edges", "threshold"}), 2) << "), " << getNum(ge, {"edges", "correct"}) << " of them in the ground truth ("
    << getNum(ge, {"edges", "truth"}) << " relationships): precision " << num(getNum(ge, {"edges", "precision"})) << ", edge ratio "
    << num(getNum(ge, {"edges", "ratio"}), 2) << ".</p>\n";
  if (ge.contains("per_predicate")) {
    h << "<table><tr><th>predicate</th><th>triples</th><th>R@3</th><th>R@5</th><th>R@50</th><th>R@100</th><th>edges kept</th>"
         "<th>edge precision</th><th>edge ratio</th></tr>\n";
    auto orDash = [](const json& r, const char* k) {
      return r.contains(k) && r[k].is_number() ? num(r[k].get<double>()) : std::string("-");
    };
    for (const auto& [p, r] : ge["per_predicate"].items())
      h << "<tr><td>" << esc(p) << "</td><td>" << r.value("triples", 0) << "</td><td>" << num(r.value("predicate_r3", 0.0)) << "</td><td>"
        << num(r.value("predicate_r5", 0.0)) << "</td><td>" << num(r.value("relationship_r50", 0.0)) << "</td><td>"
        << num(r.value("relationship_r100", 0.0)) << "</td><td>" << r.value("edges_kept", 0) << "</td><td>" << orDash(r, "edge_precision")
        << "</td><td>" << orDash(r, "edge_ratio") << "</td></tr>\n";
    h << "</table>\n";
  }
  if (ge.contains("segmentation") && ge["segmentation"].is_object()) {
    const json& s = ge["segmentation"];
    h << "<h3>Relationship-guided segmentation</h3>\n<p>accuracy " << num(s.value("accuracy", 0.0)) << ", mean IoU "
      << num(s.value("mean_iou", 0.0)) << " (" << esc(s.value("queries_file", std::string())) << ")";
    if (s.contains("reachable"))
      h << "; accuracy " << num(s.value("reachable_accuracy", 0.0)) << " over the " << s.value("reachable", 0)
        << " queries whose answers all have an instance";
    h << "</p>\n<table><tr><th>query</th><th>answers</th><th>answered objects</th><th>IoU</th><th>correct</th><th>answers with no "
         "instance</th></tr>\n";
    for (const auto& q : s["queries"]) {
      auto list = [](const json& v) {
        std::string o;
        for (const auto& x : v) o += (o.empty() ? "" : ", ") + std::to_string(x.get<int>());
        return o.empty() ? std::string("-") : o;
      };
      h << "<tr><td>" << esc(q.value("text", std::string())) << "</td><td>" << list(q["answers"]) << "</td><td>" << list(q["objects"])
        << "</td><td>" << num(q.value("iou", 0.0), 2) << "</td><td>" << (q.value("correct", false) ? "yes" : "") << "</td><td>";
      std::string unreachable;
      if (q.contains("unreachable") && q["unreachable"].is_array())
        for (const auto& u : q["unreachable"])
          if (u.is_string()) unreachable += (unreachable.empty() ? "" : ", ") + u.get<std::string>();
      h << esc(unreachable) << "</td></tr>\n";
    }
    h << "</table>\n";
  }
}

// The ground-truth graph, then every picture (PNG, SVG) of the included folders (with each predicted graph its edges
// per object); returns how many of the folders' pictures it showed.
size_t picturesSection(std::ostringstream& h, const RunFiles& rf, const std::vector<fs::path>& includes, const fs::path& parent) {
  h << "<h2>Pictures</h2>\n";
  const fs::path gtGraph = fs::path(rf.dataDir) / "scene_graph.svg";
  if (fs::exists(gtGraph)) h << figure(gtGraph, "ground-truth scene graph (" + pagePath(rf.dataDir, parent) + ")");
  size_t shown = 0;
  for (const auto& d : includes) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(d)) {
      const std::string n = e.path().filename().string();
      const bool png = e.path().extension() == ".png" && n.find("_relevancy") == std::string::npos && n.rfind("mask_", 0) != 0 &&
                       n.find("_heat") == std::string::npos;
      if (png || e.path().extension() == ".svg") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      std::string caption = d.filename().string() + "/" + f.filename().string();
      if (f.filename() == "scene_graph.svg") caption = "predicted scene graph (" + pagePath(d, parent) + ")";
      if (fs::exists(d / "segment.json")) {
        const json sj = readJsonIf(d / "segment.json");
        caption += ": \"" + sj.value("text", std::string()) + "\" (answer red, object green)";
      }
      if (f.filename().string().find("_compare") != std::string::npos) caption += " (render | heat map | ground truth)";
      h << figure(f, caption);
      ++shown;
      if (f.filename() == "scene_graph.svg" && fs::exists(d / "scene_graph.json")) h << edgesPerObject(readJsonIf(d / "scene_graph.json"));
    }
  }
  return shown;
}

}  // namespace

int cmdReport(int argc, char** argv) {
  ReportOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, reportCommandTable(), o);
  if (a.positional().size() != 1 || o.output.empty()) throw cli::UsageError("report takes one RUN and -o report.html");
  const std::string run = a.positional()[0], out = o.output;
  const RunFiles rf = loadRun(run);  // checks the run
  std::vector<fs::path> includes;
  for (const auto& d : o.include) {
    if (!fs::is_directory(d)) throw std::runtime_error("--include " + d + ": not a folder");
    includes.push_back(d);
  }
  const fs::path parent = fs::path(out).parent_path();
  if (!parent.empty() && !fs::is_directory(parent))
    throw std::runtime_error("-o " + out + ": folder " + parent.string() + " does not exist");
  const json ev = readJsonIf(fs::path(run) / "eval.json"), fe = readJsonIf(fs::path(run) / "fields_eval.json"),
             ge = readJsonIf(fs::path(run) / "graph_eval.json");
  std::ostringstream h;
  h << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>splatrel report: " << esc(pagePath(run, parent)) << "</title>\n"
    << "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;color:#222}table{border-collapse:collapse;margin:0.5em 0}"
       "td,th{border:1px solid #ccc;padding:3px "
       "8px;text-align:right}th{background:#f3f3f3}td:first-child,th:first-child,td.t{text-align:left}"
       "figure{display:inline-block;margin:6px;vertical-align:top;max-width:100%}.pic{max-width:1180px;overflow:hidden}"
       ".pic img{max-width:100%;cursor:zoom-in}.pic.full{overflow:auto}.pic.full img{max-width:none;cursor:zoom-out}"
       "figcaption{font-size:0.85em;color:#555}.miss{color:#999}.chart{margin-right:12px}</style></head><body>\n";
  h << "<h1>splatrel report</h1>\n<p>Run <code>" << esc(pagePath(run, parent)) << "</code>, data <code>"
    << esc(pagePath(rf.dataDir, parent)) << "</code>, " << rf.model.count << " Gaussians, " << rf.model.featureChannels
    << " feature channels, " << rf.options.fit.steps << " steps.</p>\n";
  trainingSection(h, rf, run, parent);
  auto missing = [&](const std::string& what, const std::string& how) {
    h << "<p class=\"miss\">" << esc(what) << ": not run (<code>" << esc(how) << "</code>)</p>\n";
  };
  // Color.
  h << "<h2>Color on held-out views</h2>\n";
  if (ev.is_null()) missing("eval.json", "splatrel eval " + pagePath(run, parent));
  else
    h << "<p>mean PSNR " << num(getNum(ev, {"mean_psnr"}), 2) << " dB, SSIM " << num(getNum(ev, {"mean_ssim"}), 4) << " over "
      << (ev.contains("views") ? ev["views"].size() : 0) << " views.</p>\n";
  heldOutSection(h, rf, o.device);
  relationQuerySection(h, fe, missing, "splatrel eval " + pagePath(run, parent) + " --fields");
  sceneGraphSection(h, ge, missing, "splatrel eval " + pagePath(run, parent) + " --graph");
  const size_t shown = picturesSection(h, rf, includes, parent);
  const fs::path gtGraph = fs::path(rf.dataDir) / "scene_graph.svg";
  if (!shown && includes.empty()) h << "<p class=\"miss\">no pictures: give --include DIR (query, graph, segment or render outputs)</p>\n";
  h << "</body></html>\n";
  writeFileAtomic(out, h.str());
  std::printf("wrote %s (%zu pictures inlined, %zu KB)\n", out.c_str(), shown + (fs::exists(gtGraph) ? 1 : 0), h.str().size() / 1024);
  return 0;
}

}  // namespace splatrel
