#pragma once
// `splatrel report RUN -o report.html`: one self-contained page (images inlined) of a run's evaluations and pictures.
namespace splatrel {
int cmdReport(int argc, char** argv);
}  // namespace splatrel
