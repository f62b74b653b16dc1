#include "tools/report_command.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/io/base64.h"
#include "engine/io/image_io.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tools/cli_args.h"
#include "tools/run_files.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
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

// An image file as an inline <img> (PNG or SVG), with a caption.
std::string figure(const fs::path& p, const std::string& caption) {
  const std::string bytes = readFileBytes(p.string());
  const std::string mime = p.extension() == ".svg" ? "image/svg+xml" : "image/png";
  return "<figure><img src=\"data:" + mime + ";base64," + base64Encode(bytes) + "\" alt=\"" + esc(caption) + "\"><figcaption>" + esc(caption) +
         "</figcaption></figure>\n";
}

json readJsonIf(const fs::path& p) {
  if (!fs::exists(p)) return nullptr;
  std::ifstream f(p);
  json j = json::parse(f, nullptr, false);
  if (j.is_discarded()) throw std::runtime_error(p.string() + ": malformed JSON");
  return j;
}

double getNum(const json& j, std::initializer_list<const char*> path) {
  const json* x = &j;
  for (const char* k : path) {
    if (!x->is_object() || !x->contains(k)) return 0.0;
    x = &(*x)[k];
  }
  return x->is_number() ? x->get<double>() : 0.0;
}
}  // namespace

int cmdReport(int argc, char** argv) {
  cli::Args a(argc, argv, 2, {"-o", "--include"}, {});
  if (a.positional().size() != 1 || !a.has("-o"))
    throw std::runtime_error("usage: splatrel report RUN -o report.html [--include DIR ...] (DIR: query, graph, segment or render outputs to show)");
  const std::string run = a.positional()[0], out = a.str("-o");
  const RunFiles rf = loadRun(run);  // checks the run
  std::vector<fs::path> includes;
  for (const auto& d : a.all("--include")) {
    if (!fs::is_directory(d)) throw std::runtime_error("--include " + d + ": not a folder");
    includes.push_back(d);
  }
  const fs::path parent = fs::path(out).parent_path();
  if (!parent.empty() && !fs::is_directory(parent)) throw std::runtime_error("-o " + out + ": folder " + parent.string() + " does not exist");
  const json ev = readJsonIf(fs::path(run) / "eval.json"), fe = readJsonIf(fs::path(run) / "fields_eval.json"),
             ge = readJsonIf(fs::path(run) / "graph_eval.json");
  std::ostringstream h;
  h << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>splatrel report: " << esc(run) << "</title>\n"
    << "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;color:#222}table{border-collapse:collapse;margin:0.5em 0}"
       "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}"
       "figure{display:inline-block;margin:6px;vertical-align:top}figure img{max-width:560px;image-rendering:pixelated}"
       "figcaption{font-size:0.85em;color:#555;max-width:560px}.miss{color:#999}</style></head><body>\n";
  h << "<h1>splatrel report</h1>\n<p>Run <code>" << esc(run) << "</code>, data <code>" << esc(rf.dataDir) << "</code>, "
    << rf.model.count << " Gaussians, " << rf.model.featureChannels << " feature channels, " << rf.options.fit.steps << " steps.</p>\n";
  auto missing = [&](const std::string& what, const std::string& how) {
    h << "<p class=\"miss\">" << esc(what) << ": not run (<code>" << esc(how) << "</code>)</p>\n";
  };
  // Color.
  h << "<h2>Color on held-out views</h2>\n";
  if (ev.is_null()) missing("eval.json", "splatrel eval " + run);
  else h << "<p>mean PSNR " << num(getNum(ev, {"mean_psnr"}), 2) << " dB, SSIM " << num(getNum(ev, {"mean_ssim"}), 4) << " over "
         << (ev.contains("views") ? ev["views"].size() : 0) << " views.</p>\n";
  // Relation queries.
  h << "<h2>Relation queries (held-out views)</h2>\n";
  if (fe.is_null()) {
    missing("fields_eval.json", "splatrel eval " + run + " --fields");
  } else {
    h << "<table><tr><th>predicate</th><th>queries</th><th>hit@1</th><th>IoU</th><th>precision</th><th>recall</th><th>chance</th></tr>\n";
    const json& rq = fe["relation_queries"];
    auto row = [&](const std::string& name, const json& r) {
      h << "<tr><td>" << esc(name) << "</td><td>" << r.value("queries", 0) << "</td><td>" << num(r.value("hit_at_1", 0.0)) << "</td><td>"
        << num(r.value("iou", 0.0)) << "</td><td>" << num(r.value("precision", 0.0)) << "</td><td>" << num(r.value("recall", 0.0)) << "</td><td>"
        << num(r.value("chance_hit_at_1", 0.0)) << "</td></tr>\n";
    };
    if (rq.contains("per_predicate"))
      for (const auto& [p, r] : rq["per_predicate"].items()) row(p, r);
    if (rq.contains("overall")) row("overall", rq["overall"]);
    h << "</table>\n<p>Rule: " << esc(fe["protocol"].value("relevancy", std::string("?"))) << "; instance ARI "
      << num(getNum(fe, {"instance", "adjusted_rand_index"})) << ", semantic top-1 " << num(getNum(fe, {"semantic", "top1"})) << ".</p>\n";
  }
  // Scene graph.
  h << "<h2>Scene graph (3DSSG protocol)</h2>\n";
  if (ge.is_null()) {
    missing("graph_eval.json", "splatrel eval " + run + " --graph");
  } else {
    h << "<table><tr><th>graph (same instances)</th><th>object R@5</th><th>object R@10</th><th>predicate R@3</th><th>predicate R@5</th>"
         "<th>relationship R@50</th><th>relationship R@100</th><th>edge precision</th><th>edge ratio</th></tr>\n";
    for (const auto& [key, name] : std::vector<std::pair<std::string, std::string>>{
             {"field", "relationship field"}, {"baseline_single_view", "2D baseline, one view"}, {"baseline_vote", "2D baseline, vote of views"}}) {
      if (!ge.contains(key)) continue;
      const json& r = ge[key];
      h << "<tr><td>" << name << "</td>";
      for (const char* k : {"object_r5", "object_r10", "predicate_r3", "predicate_r5", "relationship_r50", "relationship_r100", "edge_precision", "edge_ratio"})
        h << "<td>" << num(r.value(k, 0.0)) << "</td>";
      h << "</tr>\n";
    }
    h << "</table>\n<p>" << getNum(ge, {"objects", "matched"}) << " of " << getNum(ge, {"objects", "observable"})
      << " observable objects matched to an instance; " << ge.value("instances", 0) << " instances (" << num(getNum(ge, {"instance_ratio"}), 2)
      << " x the observable objects); " << getNum(ge, {"edges", "kept"}) << " edges kept above " << num(getNum(ge, {"edges", "threshold"}), 2) << ", "
      << getNum(ge, {"edges", "correct"}) << " of them in the ground truth (" << getNum(ge, {"edges", "truth"}) << " relationships): precision "
      << num(getNum(ge, {"edges", "precision"})) << ", edge ratio " << num(getNum(ge, {"edges", "ratio"}), 2) << ".</p>\n";
    if (ge.contains("per_predicate")) {
      h << "<table><tr><th>predicate</th><th>triples</th><th>R@3</th><th>R@5</th><th>R@50</th><th>R@100</th><th>edges kept</th>"
           "<th>edge precision</th><th>edge ratio</th></tr>\n";
      auto orDash = [](const json& r, const char* k) { return r.contains(k) && r[k].is_number() ? num(r[k].get<double>()) : std::string("-"); };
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
        << num(s.value("mean_iou", 0.0)) << " (" << esc(s.value("queries_file", std::string())) << ")</p>\n"
        << "<table><tr><th>query</th><th>answers</th><th>answered objects</th><th>IoU</th><th>correct</th></tr>\n";
      for (const auto& q : s["queries"]) {
        auto list = [](const json& v) {
          std::string o;
          for (const auto& x : v) o += (o.empty() ? "" : ", ") + std::to_string(x.get<int>());
          return o.empty() ? std::string("-") : o;
        };
        h << "<tr><td>" << esc(q.value("text", std::string())) << "</td><td>" << list(q["answers"]) << "</td><td>" << list(q["objects"])
          << "</td><td>" << num(q.value("iou", 0.0), 2) << "</td><td>" << (q.value("correct", false) ? "yes" : "") << "</td></tr>\n";
      }
      h << "</table>\n";
    }
  }
  // Pictures: the ground-truth graph beside the predicted one, then every picture of the included folders.
  h << "<h2>Pictures</h2>\n";
  const fs::path gtGraph = fs::path(rf.dataDir) / "scene_graph.svg";
  if (fs::exists(gtGraph)) h << figure(gtGraph, "ground-truth scene graph (" + rf.dataDir + ")");
  size_t shown = 0;
  for (const auto& d : includes) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(d)) {
      const std::string n = e.path().filename().string();
      const bool png = e.path().extension() == ".png" && n.find("_relevancy") == std::string::npos && n.rfind("mask_", 0) != 0 &&
                       n.find("_heat") == std::string::npos;
      if (png || n == "scene_graph.svg") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      std::string caption = d.filename().string() + "/" + f.filename().string();
      if (f.filename() == "scene_graph.svg") caption = "predicted scene graph (" + d.string() + ")";
      if (fs::exists(d / "segment.json")) {
        const json sj = readJsonIf(d / "segment.json");
        caption += ": \"" + sj.value("text", std::string()) + "\" (answer red, object green)";
      }
      if (f.filename().string().find("_compare") != std::string::npos) caption += " (render | heat map | ground truth)";
      h << figure(f, caption);
      ++shown;
    }
  }
  if (!shown && includes.empty()) h << "<p class=\"miss\">no pictures: give --include DIR (query, graph, segment or render outputs)</p>\n";
  h << "</body></html>\n";
  writeFileAtomic(out, h.str());
  std::printf("wrote %s (%zu pictures inlined, %zu KB)\n", out.c_str(), shown + (fs::exists(gtGraph) ? 1 : 0), h.str().size() / 1024);
  return 0;
}

}  // namespace splatrel
