#pragma once
// `splatrel report RUN -o report.html`: one self-contained page (images inlined) of a run's evaluations and pictures.
#include "tools/cli_args.h"

namespace splatrel {
int cmdReport(int argc, char** argv);
cli::CommandFlags reportCommandFlags();
}  // namespace splatrel
