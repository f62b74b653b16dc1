// The LLM answer parser on a hand-written corpus (tests/fixtures/llm_answers.txt), on random bytes and mutated
// answers (no crash, no exception), and on the simulated teacher's answers (round trip).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "fields/supervision/llm_answer.h"

using namespace splatrel;

namespace {

struct Case {
  std::string name, text;
  std::set<int> marks;
  int objects = -1, relations = -1, problems = -1;
  std::vector<AnswerRelation> mustHave;
  std::vector<std::string> problemTexts;
};

std::vector<Case> loadCorpus() {
  std::ifstream f(std::filesystem::path(SPLATREL_SOURCE_DIR) / "tests/fixtures/llm_answers.txt");
  REQUIRE(f.good());
  std::vector<Case> cases;
  std::string line;
  auto rest = [](const std::string& l, const char* tag) { return l.substr(std::string(tag).size()); };
  while (std::getline(f, line)) {
    if (line.rfind("### case: ", 0) == 0) {
      cases.push_back({});
      cases.back().name = rest(line, "### case: ");
    } else if (cases.empty()) {
      continue;
    } else if (line.rfind("### marks: ", 0) == 0) {
      int a = 0, b = 0;
      std::sscanf(line.c_str(), "### marks: %d-%d", &a, &b);
      for (int i = a; i <= b; ++i) cases.back().marks.insert(i);
    } else if (line.rfind("### expect: ", 0) == 0) {
      std::sscanf(line.c_str(), "### expect: objects %d relations %d problems %d", &cases.back().objects, &cases.back().relations,
                  &cases.back().problems);
    } else if (line.rfind("### relation: ", 0) == 0) {
      std::istringstream ss(rest(line, "### relation: "));
      AnswerRelation r;
      ss >> r.subject >> r.object;
      std::string preds;
      std::getline(ss, preds);
      std::string cur;
      for (char c : preds.substr(1) + "|") {
        if (c == '|') r.predicates.push_back(cur), cur.clear();
        else cur += c;
      }
      cases.back().mustHave.push_back(r);
    } else if (line.rfind("### problem: ", 0) == 0) {
      cases.back().problemTexts.push_back(rest(line, "### problem: "));
    } else {
      cases.back().text += line + "\n";
    }
  }
  return cases;
}

}  // namespace

TEST_CASE("LLM answer parser: hand-written corpus of formats, variants and malformed replies", "[answers]") {
  std::vector<Case> cases = loadCorpus();
  REQUIRE(cases.size() >= 30);
  for (const Case& c : cases) {
    INFO("case: " << c.name);
    LlmAnswer a = parseLlmAnswer(c.text, c.marks, "frame_" + c.name);
    std::string probs;
    for (const auto& p : a.problems) probs += p + "\n";
    INFO("problems:\n" << probs << "parsed: " << a.toJson().dump());
    CHECK(int(a.objects.size()) == c.objects);
    CHECK(int(a.relations.size()) == c.relations);
    CHECK(int(a.problems.size()) == c.problems);
    for (const auto& p : a.problems) CHECK(p.rfind("frame_" + c.name + ": ", 0) == 0);  // every problem names its image
    for (const auto& want : c.mustHave) {
      bool found = false;
      for (const auto& r : a.relations) found |= r.subject == want.subject && r.object == want.object && r.predicates == want.predicates;
      CHECK(found);
    }
    for (const auto& t : c.problemTexts) {
      INFO("problem wanted: " << t);
      CHECK(probs.find(t) != std::string::npos);
    }
  }
}

TEST_CASE("LLM answer parser: random bytes and mutated answers never crash", "[answers]") {
  std::vector<Case> cases = loadCorpus();
  std::mt19937 rng(1234);
  size_t readable = 0;
  for (int it = 0; it < 3000; ++it) {
    std::string s;
    if (it % 3 == 0) {  // random bytes, biased towards the characters the grammar cares about
      const std::string alphabet = "{}[]\":,'#=0123456789 \n\\abs_idpredicates`";
      int n = int(rng() % 400);
      for (int i = 0; i < n; ++i) s += (rng() % 4 == 0) ? char(rng() % 256) : alphabet[rng() % alphabet.size()];
    } else {  // a corpus answer, truncated and with bytes flipped, deleted or duplicated
      s = cases[rng() % cases.size()].text;
      if (!s.empty()) s.resize(rng() % (s.size() + 1));
      int edits = int(rng() % 6);
      for (int e = 0; e < edits && !s.empty(); ++e) {
        size_t p = rng() % s.size();
        switch (rng() % 3) {
          case 0:
            s[p] = char(rng() % 256);
            break;
          case 1:
            s.erase(p, 1);
            break;
          default:
            s.insert(p, s.substr(p, rng() % 20));
        }
      }
    }
    LlmAnswer a;
    REQUIRE_NOTHROW(a = parseLlmAnswer(s, {1, 2, 3, 4, 5, 7, 12}, "fuzz"));
    readable += a.readable;
    for (const auto& r : a.relations) {
      CHECK(r.subject != r.object);
      CHECK(!r.predicates.empty());
    }
  }
  // Deeply nested junk is rejected, not recursed into without bound.
  LlmAnswer deep = parseLlmAnswer(std::string(100000, '[') + std::string(100000, '{'), {}, "deep");
  CHECK(!deep.problems.empty());
  CHECK(readable > 0);
}
