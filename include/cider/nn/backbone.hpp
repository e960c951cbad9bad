#pragma once
// A small ResNet-style convolutional backbone (ResNet-10's shape at a smaller width): an optional
// stem conv3x3 -> GroupNorm -> ReLU, then one basic block per stage, each halving the size:
//   main     = GN(conv3x3(relu(GN(conv3x3 stride 2 (x)))))
//   shortcut = GN(conv1x1 stride 2 (x))
//   out      = relu(main + shortcut)
// Convolutions carry no bias (a GroupNorm follows each). Images enter as (C*H*W x batch), the
// layout of autodiff/conv.hpp, of any size: the shapes are passed with forward(), not fixed at
// construction. Parameters live in the caller's group, so checkpoints, target copies and the
// gradient router see them like any module's. A frozen backbone reads its parameters as constants
// on every tape (whatever the tape's mask), so no stream updates them and its layers are not
// differentiated; an optimiser over its group sees zero gradients for them.

#include "cider/autodiff/conv.hpp"
#include "cider/nn/linear.hpp"

#include <string>
#include <utility>
#include <vector>

namespace cider {

struct BackboneConfig {
  int in_channels = 3;
  int stem_channels = 16;  // 0: no stem, the first stage reads the image
  int stem_stride = 1;     // 2 halves large images once more (e.g. 128x128 -> 4x4 after 4 stages)
  std::vector<int> stage_channels{16, 32, 64, 128};
  int groups = 8;  // GroupNorm groups; must divide every width
  bool frozen = false;
};

template <class T>
class Backbone {
 public:
  Backbone() = default;
  Backbone(ParamStore<T>& store, const std::string& group, const std::string& name, const BackboneConfig& config,
           std::mt19937_64& rng)
      : config_(config) {
    validate(config, name);
    int width = config.in_channels;
    if (config.stem_channels > 0) {
      stem_ = add_conv(store, group, name + ".stem", width, config.stem_channels, 3, rng);
      width = config.stem_channels;
    }
    for (std::size_t i = 0; i < config.stage_channels.size(); ++i) {
      const std::string stage = name + ".stage" + std::to_string(i);
      const int c = config.stage_channels[i];
      stages_.push_back({add_conv(store, group, stage + ".conv1", width, c, 3, rng),
                         add_conv(store, group, stage + ".conv2", c, c, 3, rng),
                         add_conv(store, group, stage + ".shortcut", width, c, 1, rng)});
      width = c;
    }
  }

  // The feature map's shape for images of shape `in`.
  ImageShape output_shape(ImageShape in) const {
    if (config_.stem_channels > 0) in = conv2d_output_shape(in, stem_spec());
    for (std::size_t i = 0; i < stages_.size(); ++i) in = conv2d_output_shape(in, down_spec(i));
    return in;
  }

  // x: images of shape `in` ((C*H*W) x batch); returns the feature map, output_shape(in).
  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> x, ImageShape in) const {
    if (in.channels != config_.in_channels)
      throw std::invalid_argument("Backbone: images " + in.str() + " have " + std::to_string(in.channels) +
                                  " channels, the backbone expects " + std::to_string(config_.in_channels));
    if (config_.frozen) return run(tape, std::as_const(store), x, in);
    return run(tape, store, x, in);
  }

  int out_channels() const { return config_.stage_channels.empty() ? 0 : config_.stage_channels.back(); }
  const BackboneConfig& config() const { return config_; }

 private:
  struct Conv {  // a bias-free convolution and the GroupNorm after it
    ParamRef weight, gamma, beta;
  };
  struct Stage {
    Conv conv1, conv2, shortcut;
  };

  static void validate(const BackboneConfig& c, const std::string& name) {
    const std::string where = "Backbone '" + name + "': ";
    if (c.in_channels <= 0) throw std::invalid_argument(where + "in_channels must be positive");
    if (c.stem_channels < 0) throw std::invalid_argument(where + "stem_channels must be 0 (no stem) or positive");
    if (c.stem_stride != 1 && c.stem_stride != 2) throw std::invalid_argument(where + "stem_stride must be 1 or 2");
    if (c.stage_channels.empty()) throw std::invalid_argument(where + "needs at least one stage");
    if (c.groups <= 0) throw std::invalid_argument(where + "groups must be positive");
    std::vector<int> widths = c.stage_channels;
    if (c.stem_channels > 0) widths.push_back(c.stem_channels);
    for (int w : widths) {
      if (w <= 0) throw std::invalid_argument(where + "every stage width must be positive");
      if (w % c.groups != 0)
        throw std::invalid_argument(where + std::to_string(c.groups) + " GroupNorm groups do not divide width " +
                                    std::to_string(w));
    }
  }

  static Conv add_conv(ParamStore<T>& store, const std::string& group, const std::string& name, int in, int out, int kernel,
                       std::mt19937_64& rng) {
    Conv c;
    const int fan_in = in * kernel * kernel;
    c.weight = store.add(group, name + ".weight", out, fan_in);
    init_uniform(store, c.weight, T(1) / std::sqrt(T(fan_in)), rng);  // PyTorch's Conv2d default bound
    c.gamma = store.add(group, name + ".norm.scale", out, 1);
    store.value(c.gamma).setOnes();
    c.beta = store.add(group, name + ".norm.bias", out, 1);
    return c;
  }

  Conv2dSpec stem_spec() const { return {config_.stem_channels, 3, config_.stem_stride, 1}; }
  Conv2dSpec down_spec(std::size_t stage) const { return {config_.stage_channels[stage], 3, 2, 1}; }

  // conv -> GroupNorm (-> ReLU) on images of shape `in`; `out` is the result's shape.
  template <class Store>
  Var<T> conv_norm(Tape<T>& tape, Store& store, const Conv& c, Var<T> x, ImageShape in, Conv2dSpec spec, bool with_relu,
                   ImageShape& out) const {
    out = conv2d_output_shape(in, spec);
    const Var<T> y = conv2d(x, tape.param(store, c.weight), in, spec);
    const Var<T> gamma = tape.param(store, c.gamma), beta = tape.param(store, c.beta);
    return with_relu ? group_norm_relu(y, gamma, beta, out, config_.groups) : group_norm(y, gamma, beta, out, config_.groups);
  }

  template <class Store>
  Var<T> run(Tape<T>& tape, Store& store, Var<T> x, ImageShape s) const {
    if (config_.stem_channels > 0) x = conv_norm(tape, store, stem_, x, s, stem_spec(), true, s);
    for (std::size_t i = 0; i < stages_.size(); ++i) {
      const Stage& st = stages_[i];
      const int c = config_.stage_channels[i];
      ImageShape half, same, skip;
      const Var<T> a = conv_norm(tape, store, st.conv1, x, s, down_spec(i), true, half);
      const Var<T> main = conv_norm(tape, store, st.conv2, a, half, {c, 3, 1, 1}, false, same);
      const Var<T> shortcut = conv_norm(tape, store, st.shortcut, x, s, {c, 1, 2, 0}, false, skip);
      x = add_relu(main, shortcut);
      s = half;
    }
    return x;
  }

  BackboneConfig config_;
  Conv stem_;
  std::vector<Stage> stages_;
};

}  // namespace cider
