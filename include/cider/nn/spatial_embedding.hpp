#pragma once
// Spatial learned embedding over a C x H x W feature map: F learnable masks M_f (H x W), output
// per sample and channel sum_hw X[c, hw] * M_f[hw], flattened to C*F features. Masks start
// uniform in [-1/sqrt(HW), 1/sqrt(HW)].
//
// SpatialAdapter is the paper's visual adapter for one camera view: the spatial embedding, then
// Linear(features) -> LayerNorm -> tanh. It reads a backbone's feature map, or the raw image.

#include "cider/autodiff/conv.hpp"
#include "cider/autodiff/fused.hpp"
#include "cider/nn/linear.hpp"
#include "cider/nn/mlp.hpp"

namespace cider {

template <class T>
class SpatialEmbedding {
 public:
  SpatialEmbedding() = default;
  SpatialEmbedding(ParamStore<T>& store, const std::string& group, const std::string& name, int channels, int height,
                   int width, int num_masks, std::mt19937_64& rng)
      : channels_(channels), num_masks_(num_masks) {
    if (channels <= 0 || height <= 0 || width <= 0 || num_masks <= 0)
      throw std::invalid_argument("SpatialEmbedding '" + name + "': channels, height, width and masks must be positive");
    masks_ = store.add(group, name + ".masks", num_masks, height * width);
    init_uniform(store, masks_, T(1) / std::sqrt(T(height * width)), rng);
  }

  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x) const {
    return spatial_embedding(tape.param(store, masks_), x);
  }
  int out_features() const { return channels_ * num_masks_; }

 private:
  int channels_ = 0, num_masks_ = 0;
  ParamRef masks_;
};

// Parameters: <name>.embedding.masks, then <name>.projection.0.linear.{weight,bias} and
// <name>.projection.0.norm.{scale,bias} (the names and initialisation order of the encoder's
// camera path before the adapter was a module, so its checkpoints and results are unchanged).
template <class T>
class SpatialAdapter {
 public:
  SpatialAdapter() = default;
  SpatialAdapter(ParamStore<T>& store, const std::string& group, const std::string& name, ImageShape in, int num_masks,
                 int features, std::mt19937_64& rng) {
    if (features <= 0) throw std::invalid_argument("SpatialAdapter '" + name + "': features must be positive");
    embedding_ = SpatialEmbedding<T>(store, group, name + ".embedding", in.channels, in.height, in.width, num_masks, rng);
    const MlpConfig projection{{features}, true, Activation::Tanh, 0};
    projection_ = Mlp<T>(store, group, name + ".projection", embedding_.out_features(), projection, rng);
  }

  // x: feature maps of the shape given at construction ((C*H*W) x batch); returns features x batch.
  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x) const {
    return projection_.forward(tape, store, embedding_.forward(tape, store, x));
  }
  int out_features() const { return projection_.out_features(); }

 private:
  SpatialEmbedding<T> embedding_;
  Mlp<T> projection_;
};

}  // namespace cider
