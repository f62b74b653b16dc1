#include "fields/field_options.h"

namespace splatrel {

const options::Table<FieldOptions>& fieldOptionTable() {
  using F = FieldOptions;
  using options::number;
  static const options::Table<F> table = {
      options::flag("--fields", "fields", &F::enabled,
                    "train the relationship, instance fields (needs DATA/relations/store.bin: splatrel supervise)"),
      options::text("--store", "field_store", &F::store, "FILE", "relationship store (empty: DATA/relations/store.bin)"),
      options::choice("--field-design", "field_design", &F::design, {"factorized", "conditioned"},
                      "factorized: pair decoder on rendered latents; conditioned: per-query head rendered per query (the paper's)"),
      options::choice("--field-query-sampler", "field_query_sampler", &F::querySampler, {"pairs", "masks"},
                      "conditioned design: pairs: one query per pixel pair, the head on the Gaussians its ray pixel blends (the "
                      "paper's); masks: Q query masks, the head on every Gaussian"),
      number("--field-blend-min", "field_blend_min", &F::blendMin, 0, 1, "W",
             "conditioned design, pairs: Gaussians blended into a ray pixel with a lower weight are left out"),
      number("--field-queries", "field_queries", &F::queries, 1, 64, "Q", "conditioned design, masks: query masks per step"),
      number("--field-render-dims", "field_render_dims", &F::renderDims, 1, 64, "D", "conditioned design: channels rendered per query"),
      number("--field-channels", "field_channels", &F::channels, 1, 256, "C", "latent channels per Gaussian for the fields"),
      number("--fields-start", "fields_start", &F::start, 0, 10000000, "N", "field losses from step N on (the geometry settles first)"),
      number("--fields-every", "fields_every", &F::every, 1, 1000, "K",
             "field losses on every K-th step from --fields-start (the others are color-only steps)"),
      number("--field-pairs", "field_pairs", &F::pairs, 1, 1000000, "N", "pixel pairs per step"),
      number("--field-area", "field_area", &F::area, 0.01, 1, "F",
             "share of the view's 16x16 regions with masks a step draws its pairs from and renders latents in (1: all)"),
      number("--field-hidden", "field_hidden", &F::hidden, 1, 4096, "W", "width of the relation decoder's hidden layers"),
      number("--field-basis", "field_basis", &F::basis, 1, 4096, "K", "directions of the text space the relation decoder predicts in"),
      number("--instance-dim", "instance_dim", &F::instanceDim, 2, 1024, "D", "instance embedding size"),
      number("--field-lr", "field_lr", &F::lr, 0, 1, "R", "learning rate of the decoders"),
      number("--none-weight", "none_weight", &F::noneWeight, 0, 1, "W", "weight of pairs whose target is \"none\""),
      number("--self-weight", "self_weight", &F::selfWeight, 0, 10, "W", "weight of pairs inside one mask (target \"none\")"),
      number("--related-fraction", "related_fraction", &F::relatedFraction, -1, 1, "P",
             "share of pairs with a related target (-1: as the masks fall)"),
      number("--instance-weight", "instance_weight", &F::instanceWeight, 0, 100, "W", "weight of the instance contrastive loss"),
      number("--instance-margin", "instance_margin", &F::instanceMargin, 0, 2, "M", "distance different masks are pushed apart"),
      number("--semantic-weight", "semantic_weight", &F::semanticWeight, 0, 100, "W",
             "weight of the semantic loss (the teacher's class names)"),
  };
  return table;
}

}  // namespace splatrel
