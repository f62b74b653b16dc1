#include "tools/supervision_commands.h"

#include <cstdio>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <string>

#include "engine/io/image_io.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tools/cli_args.h"
#include "tools/environment.h"

namespace splatrel {

namespace fs = std::filesystem;

namespace {
void print(const std::string& s) { std::printf("%s\n", s.c_str()); }
}  // namespace

int cmdSom(int argc, char** argv) {
  cli::Args a(argc, argv, 2, {"--max-masks"}, {});
  if (a.positional().size() != 1) throw cli::UsageError("usage: splatrel som DATA [--max-masks 40]");
  int maxMasks = int(a.integer("--max-masks", 40));
  if (maxMasks < 1 || maxMasks > 255) throw std::runtime_error("--max-masks expects 1..255");
  size_t n = writeSetOfMarkImages(a.positional()[0], maxMasks, print);
  std::printf("wrote %zu Set-of-Mark images and the prompt to %s\n", n, (fs::path(a.positional()[0]) / "som").c_str());
  return n ? 0 : 1;
}

int cmdAsk(int argc, char** argv) {
  cli::Args a(argc, argv, 2, {"--endpoint", "--model", "--key-env", "--answers", "--timeout", "--retries", "--backoff", "--max-images", "--jobs"},
              {"--redo", "--no-json-mode"});
  if (a.positional().size() != 1) throw cli::UsageError("usage: splatrel ask DATA --endpoint URL --model NAME [--redo]");
  AskOptions o;
  o.endpoint = a.str("--endpoint");
  o.model = a.str("--model");
  o.apiKey = apiKeyFromEnvironment(a.str("--key-env", "OPENAI_API_KEY"));
  o.answersDir = a.str("--answers");
  o.redo = a.has("--redo");
  o.jsonMode = !a.has("--no-json-mode");
  o.timeoutSeconds = a.real("--timeout", o.timeoutSeconds);
  o.attempts = int(a.integer("--retries", 3)) + 1;
  o.backoffSeconds = a.real("--backoff", o.backoffSeconds);
  o.maxImages = int(a.integer("--max-images", -1));
  o.jobs = int(a.integer("--jobs", 1));
  if (o.attempts < 1 || o.timeoutSeconds <= 0 || o.backoffSeconds < 0) throw std::runtime_error("--retries, --timeout and --backoff must be non-negative");
  AskReport r = askDataset(a.positional()[0], o, print);
  std::printf("asked %zu, skipped %zu (already answered), failed %zu, unparseable %zu\n", r.asked, r.skipped, r.failed, r.unparseable);
  return r.failed ? 1 : 0;
}

int cmdSupervise(int argc, char** argv) {
  cli::Args a(argc, argv, 2, {"--text-encoder", "--embedding-model", "--answers", "--factor", "--max-masks", "-o", "--cache"}, {});
  if (a.positional().size() != 1) throw cli::UsageError("usage: splatrel supervise DATA [--text-encoder hash|table:FILE|http:URL] [-o FILE]");
  const std::string data = a.positional()[0];
  int factor = int(a.integer("--factor", 4));
  if (factor < 1 || factor > 64) throw std::runtime_error("--factor expects 1..64");
  const std::string out = a.str("-o", (fs::path(data) / "relations" / "store.bin").string());
  const std::string cache = a.str("--cache", (fs::path(data) / "relations" / "embedding_cache").string());
  CachedTextEncoder enc(makeTextEncoder(a.str("--text-encoder", "hash"), a.str("--embedding-model", "jina-embeddings-v3"),
                                        textEncoderKeyFromEnvironment()), cache);
  SuperviseReport rep;
  RelationshipStore s = buildSupervisionStore(data, enc, a.str("--answers"), factor, int(a.integer("--max-masks", 40)), &rep);
  fs::create_directories(fs::path(out).parent_path());
  s.save(out);
  // Every predicate the answers use, for building a `table:` encoder file (tools/write_embedding_table.py).
  std::set<std::string> preds;
  for (size_t i = 0; i < s.embeddings(); ++i)
    for (const auto& p : phrasePredicates(s.phrase(i))) preds.insert(p);
  std::string phraseList;
  for (const auto& p : preds) phraseList += p + "\n";
  writeFileAtomic((fs::path(out).parent_path() / "phrases.txt").string(), phraseList);
  std::string problems;
  for (const auto& p : rep.problems) problems += p + "\n";
  const std::string problemsFile = (fs::path(out).parent_path() / "problems.txt").string();
  writeFileAtomic(problemsFile, problems);
  std::printf("%zu frames (%zu with masks, %zu with answers), %zu related pairs, %zu distinct predicate sets, %zu class names, encoder %s\n",
              rep.frames, rep.withMasks, rep.withAnswers, rep.relations, s.embeddings(), s.classes(), s.encoderId().c_str());
  std::printf("%zu answer problems (%s); store %.2f MB -> %s\n", rep.problems.size(), problemsFile.c_str(), double(s.bytes()) / 1e6, out.c_str());
  return 0;
}

}  // namespace splatrel
