#pragma once
// The input readers under fuzzing: one target per file format a user or another tool writes. A target writes the
// input as one file of a scratch folder (beside valid companions: the images a transforms.json names, the other
// two files of a COLMAP model) and reads it with the project's reader. An input passes when it loads, or when the
// reader refuses it with a std::runtime_error whose message names the file; any other exception (a library's raw
// error, std::out_of_range, bad_alloc), a crash or a sanitizer report is a bug. Used by the libFuzzer binary
// (tests/fuzz/fuzz_main.cpp, SPLATREL_FUZZ=ON) and by the suite's deterministic replay (tests/test_fuzz_replay.cpp).
#include <functional>
#include <string>
#include <vector>

namespace splatrel::fuzz {

struct FuzzTarget {
  std::string name;
  std::string file;                                     // the input's path inside the scratch folder
  std::function<void(const std::string& dir)> prepare;  // the valid companion files, written once
  std::function<void(const std::string& dir)> read;     // reads the folder's input
  std::function<std::vector<std::string>()> seeds;      // valid inputs, the start of every corpus
};

const std::vector<FuzzTarget>& fuzzTargets();
const FuzzTarget& fuzzTarget(const std::string& name);  // throws listing the names

// Writes `bytes` as the target's input in `dir` (prepared) and reads it: "" when it loads or is refused cleanly,
// else what went wrong. `refused` (optional): whether the reader refused it.
std::string runFuzzInput(const FuzzTarget& t, const std::string& dir, const std::string& bytes, bool* refused = nullptr);

// A deterministic mutation of `seed` (bit flips, byte sets, truncation, duplicated or inserted chunks, numbers in
// text replaced by extreme ones), by `rng` state.
std::string mutate(const std::string& seed, uint64_t& rng);

}  // namespace splatrel::fuzz
