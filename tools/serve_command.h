#pragma once
// splatrel serve RUN [--port 8080] [--host 127.0.0.1]: the browser viewer (docs/viewer.md).
#include "tools/cli_args.h"

namespace splatrel {
int cmdServe(int argc, char** argv);
cli::CommandFlags serveCommandFlags();
}  // namespace splatrel
