#pragma once
// The 2D supervision commands' work: Set-of-Mark images (som), asking a model (ask) and building the store
// (supervise).
#include <functional>
#include <string>
#include <vector>

#include "fields/supervision/relationship_store.h"
#include "fields/supervision/text_encoder.h"

namespace splatrel {

using LogFn = std::function<void(const std::string&)>;

// `splatrel som`: Set-of-Mark image, marks file and prompt for every frame with masks: DATA/som/STEM.png,
// DATA/som/STEM.json ({image, marks: [{mark, source_id, area, anchor}]}), DATA/som/prompt.txt. Returns the count.
size_t writeSetOfMarkImages(const std::string& dataDir, int maxMasks, const LogFn& log);

// How `splatrel ask` talks to an OpenAI-compatible chat completions endpoint.
struct AskOptions {
  std::string endpoint;    // e.g. https://api.openai.com/v1/chat/completions
  std::string model;       // e.g. gpt-4o, llama3.2-vision
  std::string apiKey;      // sent as a bearer token when set (local servers need none); the CLI reads it from --key-env
  std::string answersDir;  // default DATA/answers
  bool redo = false;       // re-ask images whose stored answer does not parse
  bool jsonMode = true;    // response_format json_object (turn off for servers without it)
  double timeoutSeconds = 120;
  int attempts = 4;             // tries per image while the server answers 408/429/5xx or not at all
  double backoffSeconds = 2.0;  // first retry wait; doubles each time
  int maxImages = -1;           // ask at most this many (-1 = all)
  int jobs = 1;                 // requests in flight at once
};

struct AskReport {
  size_t asked = 0, skipped = 0, failed = 0, unparseable = 0;
  std::vector<std::string> errors;
};

// `splatrel ask`: sends each Set-of-Mark image with the prompt and stores the reply text as ANSWERS/STEM.txt
// (atomic) with ANSWERS/STEM.meta.json, `jobs` requests at a time. Resumable: images with a stored answer are
// skipped (with `redo`, only those whose answer parses). Errors come back sorted by image.
AskReport askDataset(const std::string& dataDir, const AskOptions& options, const LogFn& log);

// What `splatrel supervise` found while building the store.
struct SuperviseReport {
  size_t frames = 0, withMasks = 0, withAnswers = 0, relations = 0, ignoredRelations = 0;
  std::vector<std::string> problems;
};

// `splatrel supervise`: the relationship store of a dataset (masks in Set-of-Mark numbering, parsed answers,
// embeddings from `encoder`); frames without masks or answers get no relations.
RelationshipStore buildSupervisionStore(const std::string& dataDir, TextEncoder& encoder, const std::string& answersDir, int factor,
                                        int maxMasks, SuperviseReport* report);

}  // namespace splatrel
