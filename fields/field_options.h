#pragma once
// The options of `fit --fields` (their flags, config.json keys and ranges in one table).
#include <string>

#include "engine/options/option_table.h"

namespace splatrel {

// How `fit --fields` trains the fields (saved to RUN/config.json with the fit's options).
struct FieldOptions {
  bool enabled = false;  // train the fields (needs DATA/relations/store.bin, from `splatrel supervise`)
  // factorized: latents rendered once, the pair decoder on rendered pixels; conditioned (the paper's): a head gives
  // every Gaussian a feature per sampled query, rendered per query (docs/fields.md compares them).
  std::string design = "factorized";
  // conditioned: how a step draws its queries. pairs (the paper's sampler): every pixel pair is its own query, the
  // head runs on the Gaussians the ray pixel blends; masks: Q query masks, the head on every Gaussian per query,
  // rendered as Q x D channels.
  std::string querySampler = "pairs";
  double blendMin = 0.01;  // conditioned, pairs: Gaussians blended into a ray pixel with less weight are left out
  int queries = 4;         // conditioned, masks: query masks per step (their pairs are kept, the others dropped)
  int renderDims = 16;     // conditioned: channels the head renders per query (a linear map takes them to the basis)
  std::string store;       // the relationship store; empty: DATA/relations/store.bin
  int channels = 16;       // latent channels per Gaussian (the fit's --features)
  int start = 500;         // field losses from this step on (the geometry settles first)
  int every = 1;           // then on every this many steps (the others render color only)
  int pairs = 4096;        // (ray, query) pixel pairs per step
  // share of the view's 16x16 regions (of those with masks) a step draws its pairs from and renders the latents
  // in, drawn anew each step (1: the whole view); the conditioned design with query masks renders whole views
  double area = 0.5;
  int hidden = 64;               // width of the relation decoder's two hidden layers
  int basis = 64;                // the relation decoder predicts in at most this many directions of the text space
  int instanceDim = 16;          // instance embedding size
  double lr = 1e-3;              // decoders' learning rate
  double noneWeight = 0.5;       // weight of pairs whose target is "none" (lower: the teacher may have missed a relation)
  double selfWeight = 1.0;       // weight of pairs inside one mask (certainly "none": nothing relates to itself)
  double relatedFraction = 0.5;  // share of sampled pairs with a related target (< 0: as the masks fall)
  double instanceWeight = 0.1;   // weight of the instance contrastive loss
  double instanceMargin = 1.0;   // different masks are pushed this far apart
  double semanticWeight = 0.5;   // weight of the semantic cosine loss (class names of the teacher's `objects`)
};
const options::Table<FieldOptions>& fieldOptionTable();

}  // namespace splatrel
