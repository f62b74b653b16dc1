#include "tools/supervision_commands.h"

#include <cstdio>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <string>

#include "engine/io/image_io.h"
#include "fields/supervision/mask_io.h"
#include "fields/supervision/supervision_layout.h"
#include "fields/supervision/supervision_pipeline.h"
#include "tools/cli_args.h"
#include "tools/environment.h"

namespace splatrel {

namespace fs = std::filesystem;

namespace {
void print(const std::string& s) { std::printf("%s\n", s.c_str()); }
}  // namespace

namespace {
struct SomOptions {
  int maxMasks = kSetOfMarkMaxMasks;
};
const options::Table<SomOptions>& somCommandTable() {
  static const options::Table<SomOptions> table = {
      options::number("--max-masks", "max_masks", &SomOptions::maxMasks, 1, 255, "N", "masks numbered per image, largest first"),
  };
  return table;
}

struct AskCommandOptions {
  AskOptions ask;
  std::string keyEnv = "OPENAI_API_KEY";
  int retries = 3;
};
const options::Table<AskCommandOptions>& askCommandTable() {
  using A = AskCommandOptions;
  using options::number;
  static const options::Table<A> table = [] {
    const options::Table<AskOptions> ask = {
        options::text("--endpoint", "endpoint", &AskOptions::endpoint, "URL", "an OpenAI-compatible /v1/chat/completions (required)"),
        options::text("--model", "model", &AskOptions::model, "NAME",
                      "the model the endpoint serves, e.g. gpt-4o, llama3.2-vision (required)"),
        options::text("--answers", "answers", &AskOptions::answersDir, "DIR", "where the answers go (empty: DATA/answers)"),
        options::flag("--redo", "redo", &AskOptions::redo, "re-ask images whose stored answer does not parse"),
        options::unset("--no-json-mode", "json_mode", &AskOptions::jsonMode, "no response_format json_object (servers without it)"),
        number("--timeout", "timeout", &AskOptions::timeoutSeconds, 0.001, 86400, "S", "seconds per request"),
        number("--backoff", "backoff", &AskOptions::backoffSeconds, 0, 3600, "S", "first retry wait in seconds; doubles each time"),
        number("--max-images", "max_images", &AskOptions::maxImages, -1, 1e9, "N", "ask at most N images (-1: all)"),
        number("--jobs", "jobs", &AskOptions::jobs, 1, 64, "N", "requests in flight at once"),
    };
    return options::concat(
        {options::text("--key-env", "key_env", &A::keyEnv, "VAR",
                       "the environment variable holding the API key (unset: no key, as local servers need)"),
         number("--retries", "retries", &A::retries, 0, 100, "N", "retries per image while the server answers 408/429/5xx or not at all")},
        options::lift(ask, &A::ask));
  }();
  return table;
}

struct SuperviseOptions {
  std::string textEncoder = "hash", embeddingModel = "jina-embeddings-v3", answers, output, cache;
  int factor = 4, maxMasks = kSetOfMarkMaxMasks;
};
const options::Table<SuperviseOptions>& superviseCommandTable() {
  using S = SuperviseOptions;
  static const options::Table<S> table = {
      options::text("--text-encoder", "text_encoder", &S::textEncoder, "SPEC",
                    "hash | wordnet[:DIR] | table:FILE | http:URL (docs/fields.md)"),
      options::text("--embedding-model", "embedding_model", &S::embeddingModel, "M", "the model an http: encoder asks for"),
      options::text("--answers", "answers", &S::answers, "DIR", "the teacher's answers (empty: DATA/answers)"),
      options::number("--factor", "factor", &S::factor, 1, 64, "F", "the masks are stored at 1/F of the image size"),
      options::number("--max-masks", "max_masks", &S::maxMasks, 1, 255, "N", "masks per image, largest first (as som numbered them)"),
      options::text("-o", "output", &S::output, "FILE", "the store (empty: DATA/relations/store.bin)"),
      options::text("--cache", "cache", &S::cache, "DIR", "the embedding cache (empty: DATA/relations/embedding_cache)"),
  };
  return table;
}
}  // namespace

cli::CommandFlags somCommandFlags() { return cli::commandFlags(somCommandTable()); }
cli::CommandFlags askCommandFlags() { return cli::commandFlags(askCommandTable()); }
cli::CommandFlags superviseCommandFlags() { return cli::commandFlags(superviseCommandTable()); }

int cmdSom(int argc, char** argv) {
  SomOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, somCommandTable(), o);
  if (a.positional().size() != 1) throw cli::UsageError("som takes one DATA folder");
  size_t n = writeSetOfMarkImages(a.positional()[0], o.maxMasks, print);
  std::printf("wrote %zu Set-of-Mark images and the prompt to %s\n", n, (fs::path(a.positional()[0]) / "som").c_str());
  return n ? 0 : 1;
}

int cmdAsk(int argc, char** argv) {
  AskCommandOptions c;
  cli::Args a = cli::parseCommandLine(argc, argv, askCommandTable(), c);
  if (a.positional().size() != 1) throw cli::UsageError("ask takes one DATA folder");
  if (c.ask.endpoint.empty() || c.ask.model.empty()) throw cli::UsageError("ask needs --endpoint URL and --model NAME");
  AskOptions o = c.ask;
  o.apiKey = apiKeyFromEnvironment(c.keyEnv);
  o.attempts = c.retries + 1;
  AskReport r = askDataset(a.positional()[0], o, print);
  std::printf("asked %zu, skipped %zu (already answered), failed %zu, unparseable %zu\n", r.asked, r.skipped, r.failed, r.unparseable);
  return r.failed ? 1 : 0;
}

int cmdSupervise(int argc, char** argv) {
  SuperviseOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, superviseCommandTable(), o);
  if (a.positional().size() != 1) throw cli::UsageError("supervise takes one DATA folder");
  const std::string data = a.positional()[0];
  const int factor = o.factor;
  const std::string out = relationStorePath(data, o.output);
  const std::string cache = o.cache.empty() ? (fs::path(data) / "relations" / "embedding_cache").string() : o.cache;
  CachedTextEncoder enc(makeTextEncoder(o.textEncoder, o.embeddingModel, textEncoderKeyFromEnvironment()), cache);
  SuperviseReport rep;
  RelationshipStore s = buildSupervisionStore(data, enc, o.answers, factor, o.maxMasks, &rep);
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
  std::printf(
      "%zu frames (%zu with masks, %zu with answers), %zu related pairs, %zu distinct predicate sets, %zu class names, encoder %s\n",
      rep.frames, rep.withMasks, rep.withAnswers, rep.relations, s.embeddings(), s.classes(), s.encoderId().c_str());
  std::printf("%zu answer problems (%s); store %.2f MB -> %s\n", rep.problems.size(), problemsFile.c_str(), double(s.bytes()) / 1e6,
              out.c_str());
  return 0;
}

}  // namespace splatrel
