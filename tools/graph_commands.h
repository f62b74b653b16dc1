#pragma once
// The scene-graph commands of the CLI (over fields/graph/): graph.
#include <chrono>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "fields/graph/edge_rules.h"
#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/segmentation.h"
#include "fields/field_decoders.h"
#include "tools/cli_args.h"
#include "tools/run_files.h"

namespace splatrel {
struct Dataset;
class VulkanContext;
int cmdGraph(int argc, char** argv);  // splatrel graph RUN -o DIR ...
struct GraphCommandOptions;
// splatrel eval RUN --graph ...: queriesFile (--queries, may be empty) adds the segmentation queries.
int evalGraph(const std::string& run, const GraphCommandOptions& options, const std::string& queriesFile);
int cmdSegment(int argc, char** argv);  // splatrel segment RUN "TEXT" -o DIR ...
// The vocabularies `graph` uses when none is given: a scene dataset's object classes (else the store's class
// names), and the predicates of the field's trained sets with "none" first.
std::vector<std::string> defaultClassVocabulary(const RunFiles& rf);
std::vector<std::string> defaultPredicateVocabulary(const FieldDecoders& dec);

// The options graph, eval --graph, segment and serve share (their table: graphOptionTable).
struct GraphCommandOptions {
  GraphOptions graph;                      // instances, labels, pairs; its edgeThreshold and fieldViews are the edge rule's too
  EdgeRuleOptions edges;                   // the fused rule's consistency switch
  std::string vocab, classes, predicates;  // --vocab DIR or --classes FILE / --predicates FILE (empty: the run's)
  std::string textEncoder, device;
  std::string relevancy = "vocabulary", latents = "lifted", edgeRule = "fused";
  std::string instances = "auto";  // auto: masks where the training views have mask files, else modes
};
const options::Table<GraphCommandOptions>& graphOptionTable();
// --relevancy's value as the rule ("vocabulary" or "canonical"; anything else throws naming the flag).
RelevancyMode relevancyModeOf(const std::string& name);
// The flags of graph and segment, for the help and docs/cli.md.
cli::CommandFlags graphCommandFlags();
cli::CommandFlags segmentCommandFlags();
// What graph, eval --graph, segment and serve share: the run, its field, the vocabularies and the options, all
// checked (errors name the flag or file).
struct GraphSetup {
  RunFiles rf;
  FieldDecoders dec;
  std::unique_ptr<TextEncoder> enc;
  std::vector<std::string> classNames, predicateNames;
  GraphOptions go;
  std::string relevancy, latents, device;
  std::string instances;                    // "masks" (the training views' masks, where they have them) or "modes" (the embedding's)
  std::shared_ptr<MaskObservations> masks;  // with "masks": what go.masks points to (keepGraphEdges observes them otherwise)
  std::string edgeRule;                     // --edge-rule: "fused" (default) or "threshold"
  EdgeRuleOptions edges;
  // Set by keepGraphEdges: the rule used ("threshold" where there is no store or no masks), the teacher's evidence
  // on the graph's instances (null without a store) and what the rules removed.
  std::string edgeRuleUsed = "threshold";
  std::shared_ptr<TeacherEvidence> evidence;
  EdgeRuleReport edgeReport;
  int labelsFused = 0;  // fused rule: instances whose label the teacher's views changed (fuseLabels)
  // Seconds per stage (load, observe masks, lift latents, ...), in order: graph and eval print them.
  std::vector<std::pair<std::string, double>> stages;
  std::chrono::steady_clock::time_point last = std::chrono::steady_clock::now();
  void stage(const std::string& name);  // closes the stage running since the last call
  std::string stagesText() const;
};
GraphSetup graphSetup(const GraphCommandOptions& options, const std::string& run);
// The training views' masks on setup.rf.model (observeMasks), into setup.masks (graphSetup calls it where the
// instances come from masks; again after setup.rf.model is replaced, with setup.go.masks pointed at them).
void observeTrainingMasks(GraphSetup& setup);
// The graph as `graph` builds it: latents lifted from the training renders (--latents lifted), instances, labels
// and pairs, then the kept edges (keepGraphEdges); latentsOut (optional) gets the per-Gaussian latents it used.
// `run` names the run in errors.
PredictedGraph buildGraph(GraphSetup& setup, const std::string& run, std::vector<float>* latentsOut = nullptr);
// What `segment` answers for `text` (lifted latents, the instances without pairs, the teacher's evidence on them,
// then segmentInstances); ds is the run's dataset. r.graph holds the instances.
SegmentResult segmentWithSetup(GraphSetup& setup, VulkanContext& ctx, const Dataset& ds, const std::string& text);
// The run's relationship store (its fit options', else DATA/relations/store.bin).
std::string storePathOf(const RunFiles& rf);
// The graph's kept edges by setup.edgeRule: the teacher's evidence lifted onto g's instances (the store and the
// training views' masks), then keepEdges; without a store or masks the plain threshold rule of buildSceneGraph stays.
void keepGraphEdges(GraphSetup& setup, PredictedGraph& g);
// Renders one value per Gaussian as a channel (normalized by alpha, 0 where alpha < 0.5); `rgb` (optional) gets
// the color render.
std::vector<float> renderChannel(VulkanContext& ctx, const GaussianModel& model, int shDegree, const glm::vec3& background,
                                 const Camera& cam, const std::vector<float>& values, std::vector<float>* rgb);
}  // namespace splatrel
