#pragma once
// The field commands of the CLI: eval --fields and query (over fields/).
#include <string>

#include "tools/cli_args.h"

namespace splatrel {
// `splatrel eval RUN --fields`: the relation-query protocol on the held-out views (table + RUN/fields_eval.json).
int evalFields(const std::string& run, const std::string& device, const std::string& textEncoder, const std::string& relevancy);
int cmdQuery(int argc, char** argv);  // splatrel query RUN ...
cli::CommandFlags queryCommandFlags();
}  // namespace splatrel
