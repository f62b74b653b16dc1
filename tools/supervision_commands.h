#pragma once
// The 2D supervision commands of the CLI: som, ask, supervise (thin wrappers over fields/supervision).
#include "tools/cli_args.h"

namespace splatrel {
int cmdSom(int argc, char** argv);        // splatrel som DATA [--max-masks 40]
int cmdAsk(int argc, char** argv);        // splatrel ask DATA --endpoint URL --model NAME [...]
int cmdSupervise(int argc, char** argv);  // splatrel supervise DATA [--text-encoder hash ...]
cli::CommandFlags somCommandFlags();
cli::CommandFlags askCommandFlags();
cli::CommandFlags superviseCommandFlags();
}  // namespace splatrel
