#include "fields/supervision/supervision_pipeline.h"

#include <nlohmann/json.hpp>

#include <atomic>
#include <mutex>
#include <thread>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "engine/io/base64.h"
#include "engine/io/image_io.h"
#include "fields/supervision/http_client.h"
#include "fields/supervision/llm_answer.h"
#include "fields/supervision/mask_io.h"
#include "fields/supervision/set_of_mark.h"
#include "fields/supervision/supervision_layout.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
Image rgbOf(const Image& img) {
  const float white[3] = {1, 1, 1};
  return compositeRgb(img, white);
}
}  // namespace

size_t writeSetOfMarkImages(const std::string& dataDir, int maxMasks, const LogFn& log) {
  auto frames = supervisionFrames(dataDir);
  fs::create_directories(somDir(dataDir));
  writeFileAtomic((fs::path(somDir(dataDir)) / "prompt.txt").string(), setOfMarkPrompt());
  size_t n = 0;
  for (const auto& f : frames) {
    if (f.maskPath.empty()) {
      log(f.stem + ": no masks, skipped");
      continue;
    }
    Image rgb = rgbOf(loadImage(f.imagePath));
    auto masks = somNumbering(loadMasks(f.maskPath, rgb.width, rgb.height), maxMasks);
    auto map = compositeMarks(masks, rgb.width, rgb.height);
    auto anchors = markAnchors(map, rgb.width, rgb.height);
    const auto labels = placeMarkLabels(map, rgb.width, rgb.height);
    savePng(somImagePath(dataDir, f.stem), drawSetOfMark(rgb, map, labels));
    json marks = json::array();
    for (const auto& m : masks) {
      json e{{"mark", m.mark}, {"source_id", m.sourceId}, {"area", m.area}};
      for (const auto& a : anchors)
        if (a.mark == m.mark) e["anchor"] = {a.x, a.y};
      for (const auto& l : labels)
        if (l.mark == m.mark) e["label_box"] = {l.x0, l.y0, l.x1, l.y1};
      marks.push_back(e);  // a mask hidden entirely under smaller ones has no anchor
    }
    writeFileAtomic((fs::path(somDir(dataDir)) / (f.stem + ".json")).string(),
                    json{{"image", fs::relative(f.imagePath, dataDir).string()},
                         {"masks_file", fs::relative(f.maskPath, dataDir).string()},
                         {"marks", marks}}
                            .dump(1) +
                        "\n");
    ++n;
  }
  return n;
}

AskReport askDataset(const std::string& dataDir, const AskOptions& o, const LogFn& log) {
  if (o.endpoint.empty()) throw std::runtime_error("ask: --endpoint is required (an OpenAI-compatible /v1/chat/completions URL)");
  if (o.model.empty()) throw std::runtime_error("ask: --model is required");
  if (o.jobs < 1) throw std::runtime_error("ask: --jobs must be at least 1");
  const fs::path answers = o.answersDir.empty() ? fs::path(dataDir) / "answers" : fs::path(o.answersDir);
  fs::create_directories(answers);
  const std::string prompt = setOfMarkPrompt();
  const auto headers = bearerHeader(o.apiKey);
  AskReport rep;
  std::mutex m;  // guards rep and log
  auto say = [&](const std::string& line) {
    std::lock_guard<std::mutex> l(m);
    log(line);
  };

  // Which images to ask: those with a Set-of-Mark image and no stored answer (with redo: none that parses).
  struct Job {
    std::string stem, som;
    std::set<int> marks;
  };
  std::vector<Job> jobs;
  for (const auto& f : supervisionFrames(dataDir)) {
    const std::string som = somImagePath(dataDir, f.stem);
    const fs::path marksFile = fs::path(somDir(dataDir)) / (f.stem + ".json");
    if (!fs::exists(som) || !fs::exists(marksFile)) continue;  // no masks: nothing to ask
    const fs::path out = answers / (f.stem + ".txt");
    Job j{f.stem, som, {}};
    for (const auto& mk : json::parse(readFileBytes(marksFile.string()))["marks"]) {
      if (!mk.contains("mark") || !mk["mark"].is_number_integer())
        throw std::runtime_error(marksFile.string() + ": a mark without an integer 'mark'");
      j.marks.insert(mk["mark"].get<int>());
    }
    if (fs::exists(out)) {
      bool readable = parseLlmAnswer(readFileBytes(out.string()), j.marks, out.string()).readable;
      if (!o.redo || readable) {
        ++rep.skipped;
        continue;
      }
      log(f.stem + ": stored answer does not parse, asking again");
    }
    if (o.maxImages >= 0 && jobs.size() >= size_t(o.maxImages)) break;
    jobs.push_back(std::move(j));
  }

  // Ask with `jobs` requests in flight; every image's files are its own, so the order of completion is free.
  std::atomic<size_t> next{0}, done{0};
  auto work = [&] {
    for (size_t k; (k = next++) < jobs.size();) {
      const Job& j = jobs[k];
      const fs::path out = answers / (j.stem + ".txt");
      json req{
          {"model", o.model},
          {"temperature", 0},
          {"messages",
           json::array(
               {{{"role", "user"},
                 {"content", json::array({{{"type", "text"}, {"text", prompt}},
                                          {{"type", "image_url"},
                                           {"image_url", {{"url", "data:image/png;base64," + base64Encode(readFileBytes(j.som))}}}}})}}})}};
      if (o.jsonMode) req["response_format"] = {{"type", "json_object"}};
      int tries = 0;
      HttpResponse r = httpPostJsonWithRetry(o.endpoint, req.dump(), headers, o.timeoutSeconds, o.attempts, o.backoffSeconds, &tries);
      const std::string progress = "[" + std::to_string(++done) + "/" + std::to_string(jobs.size()) + "] " + j.stem + ": ";
      std::string content, error;
      if (!r.ok()) {
        error = (r.status ? "HTTP " + std::to_string(r.status) + ": " + r.body.substr(0, 200) : r.error) + " (after " +
                std::to_string(tries) + " tries)";
      } else {
        json body = json::parse(r.body, nullptr, false);
        if (!body.is_discarded() && body.contains("choices") && body["choices"].is_array() && !body["choices"].empty() &&
            body["choices"][0].contains("message") && body["choices"][0]["message"].contains("content") &&
            body["choices"][0]["message"]["content"].is_string())
          content = body["choices"][0]["message"]["content"].get<std::string>();
        else error = "reply has no choices[0].message.content: " + r.body.substr(0, 200);
      }
      if (!error.empty()) {
        say(progress + error);
        std::lock_guard<std::mutex> l(m);
        rep.errors.push_back(j.stem + ": " + error);
        ++rep.failed;
        continue;
      }
      LlmAnswer a = parseLlmAnswer(content, j.marks, out.string());
      json meta{{"model", o.model},       {"endpoint", o.endpoint},          {"status", r.status},    {"tries", tries},
                {"readable", a.readable}, {"relations", a.relations.size()}, {"problems", a.problems}};
      writeFileAtomic(out.string(), content);
      writeFileAtomic((answers / (j.stem + ".meta.json")).string(), meta.dump(1) + "\n");
      say(progress + std::to_string(a.objects.size()) + " objects, " + std::to_string(a.relations.size()) + " relations" +
          (a.problems.empty() ? "" : ", " + std::to_string(a.problems.size()) + " problems"));
      std::lock_guard<std::mutex> l(m);
      ++rep.asked;
      if (!a.readable) ++rep.unparseable;
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min<int>(o.jobs, int(jobs.size())); ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  std::sort(rep.errors.begin(), rep.errors.end());
  return rep;
}

RelationshipStore buildSupervisionStore(const std::string& dataDir, TextEncoder& encoder, const std::string& answersDir, int factor,
                                        int maxMasks, SuperviseReport* report) {
  SuperviseReport rep;
  RelationshipStoreBuilder b(encoder, factor);
  for (const auto& f : supervisionFrames(dataDir, answersDir)) {
    ++rep.frames;
    Image img = loadImage(f.imagePath);
    std::vector<MaskRegion> masks;
    std::vector<MarkRelation> rel;
    std::map<int, std::string> objects;
    if (!f.maskPath.empty()) {
      masks = somNumbering(loadMasks(f.maskPath, img.width, img.height), maxMasks);
      ++rep.withMasks;
      if (!f.answerPath.empty()) {
        std::set<int> marks;
        for (const auto& m : masks) marks.insert(m.mark);
        LlmAnswer a = parseLlmAnswer(readFileBytes(f.answerPath), marks, f.answerPath);
        ++rep.withAnswers;
        rep.problems.insert(rep.problems.end(), a.problems.begin(), a.problems.end());
        for (const auto& r : a.relations) rel.push_back({r.subject, r.object, r.predicates});
        objects = a.objects;
        rep.relations += rel.size();
      }
    }
    b.addImage(img.width, img.height, std::move(masks), rel, objects);
  }
  RelationshipStore s = b.finish();
  rep.ignoredRelations = b.ignoredRelations();
  if (report) *report = rep;
  return s;
}

}  // namespace splatrel
