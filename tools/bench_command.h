#pragma once
// `splatrel bench`: per-stage timings of a training step on synthetic scenes.
#include "tools/cli_args.h"

namespace splatrel {
int runBench(int argc, char** argv);
cli::CommandFlags benchCommandFlags();
}  // namespace splatrel
