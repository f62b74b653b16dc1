#pragma once
// `splatrel bench`: per-stage timings of a training step on synthetic scenes.
namespace splatrel {
int runBench(int argc, char** argv);
}
