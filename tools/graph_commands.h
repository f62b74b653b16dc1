#pragma once
// The scene-graph commands of the CLI (over fields/graph/): graph.
#include <string>
#include <vector>

#include "fields/relation_field.h"
#include "tools/run_files.h"

namespace splatrel {
int cmdGraph(int argc, char** argv);   // splatrel graph RUN -o DIR ...
int evalGraph(int argc, char** argv);  // splatrel eval RUN --graph ...
int cmdSegment(int argc, char** argv);  // splatrel segment RUN "TEXT" -o DIR ...
// The vocabularies `graph` uses when none is given: a scene dataset's object classes (else the store's class
// names), and the predicates of the field's trained sets with "none" first.
std::vector<std::string> defaultClassVocabulary(const RunFiles& rf);
std::vector<std::string> defaultPredicateVocabulary(const FieldDecoders& dec);
}  // namespace splatrel
