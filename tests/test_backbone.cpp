// The convolutional backbone (nn/backbone.hpp), the visual adapter (SpatialAdapter in
// nn/spatial_embedding.hpp) and the encoder that puts them together (nn/encoder.hpp): shapes,
// values against the ops composed by hand, finite-difference Jacobians in double with respect to
// the images and every parameter, batch independence, the frozen flag, the encoder without a
// backbone unchanged, no allocation after warm-up, and bad configurations.
#include "alloc_counter.hpp"

#include <doctest/doctest.h>

#include "cider/autodiff/grad_check.hpp"
#include "cider/nn/backbone.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/policy_runner.hpp"

#include <random>

#include "expect_jacobian.hpp"
#include "test_util.hpp"

using namespace cider;
using M = Matrix<double>;
using Mf = Matrix<float>;
using V = Var<double>;
using Vars = std::vector<V>;
using test::expect_jacobian;
using test::random_matrix;
using test::expect_message;
using test::invalid_argument_message;
using Index = Eigen::Index;

namespace {

// The tensor of the store named `name` (in any group).
template <class T>
ParamRef tensor(const ParamStore<T>& store, const std::string& name) {
  for (int g = 0; g < store.num_groups(); ++g)
    for (const auto& t : store.group_at(g).tensors)
      if (t.name == name) return ParamRef{g, t.offset, t.rows, t.cols};
  throw std::out_of_range("no tensor " + name);
}

// Every parameter gradient of sum(R .* output) against central differences (all entries probed).
template <class Build>
void expect_param_jacobian(ParamStore<double>& store, Build&& build, unsigned seed) {
  Tape<double> probe;
  const V y = build(probe, store);
  const M r = random_matrix(y.rows(), y.cols(), seed);
  const GradCheckResult res = check_param_gradient(
      store, GroupMask::all(), [&](Tape<double>& t, ParamStore<double>& s) { return sum(mul(build(t, s), t.constant(r))); },
      {}, 1 << 20);
  INFO(res.worst);
  CHECK(res.ok);
  CHECK(res.max_abs_error < 1e-6);
}

// A small backbone in double: 2-channel images, a stem of 4, stages of 4 and 6 (2 groups).
// `state_dim` proprio entries and two RGB views ("wrist_1" and `second`, side x side) through one
// backbone: the default one, or stages of `stages` widths after an 8-wide stem; `features` per
// view's adapter (0: the default).
EncoderConfig two_view_config(int state_dim, const char* second, int side, int features = 0, std::vector<int> stages = {}) {
  EncoderConfig ec;
  ec.state_dim = state_dim;
  ec.cameras = {CameraSpec{"wrist_1", 3, side, side}, CameraSpec{second, 3, side, side}};
  if (features > 0) ec.image_features = features;
  ec.backbone = BackboneConfig{};
  if (!stages.empty()) {
    ec.backbone->stage_channels = std::move(stages);
    ec.backbone->stem_channels = 8;
  }
  return ec;
}

BackboneConfig small_config() {
  BackboneConfig c;
  c.in_channels = 2;
  c.stem_channels = 4;
  c.stage_channels = {4, 6};
  c.groups = 2;
  return c;
}

}  // namespace

TEST_CASE("backbone: output shapes") {
  ParamStore<float> store;
  std::mt19937_64 rng(1);
  const Backbone<float> net(store, "encoder", "backbone", BackboneConfig{}, rng);
  const ImageShape o = net.output_shape({3, 64, 64});
  CHECK(o.channels == 128);
  CHECK(o.height == 4);
  CHECK(o.width == 4);
  CHECK(net.out_channels() == 128);
  Tape<float> t;
  const Mf x = Mf::Random(3 * 64 * 64, 2);
  const Var<float> y = net.forward(t, store, t.view(x), {3, 64, 64});
  CHECK(y.rows() == 128 * 16);
  CHECK(y.cols() == 2);
  BackboneConfig wide;
  wide.stem_stride = 2;  // 128x128 -> 4x4, as ResNet-10 on the paper's images
  const Backbone<float> strided(store, "encoder", "strided", wide, rng);
  CHECK(strided.output_shape({3, 128, 128}).height == 4);
  CHECK(strided.output_shape({3, 96, 96}).width == 3);
  BackboneConfig odd = small_config();
  odd.stem_channels = 0;
  const Backbone<float> no_stem(store, "encoder", "odd", odd, rng);
  const ImageShape os = no_stem.output_shape({2, 9, 7});  // 9 -> 5 -> 3, 7 -> 4 -> 2
  CHECK(os.channels == 6);
  CHECK(os.height == 3);
  CHECK(os.width == 2);
  // Parameters: per convolution a weight and the GroupNorm's scale and bias, in the caller's group.
  CHECK(store.num_groups() == 1);
  CHECK(store.group_at(0).tensors.front().name == "backbone.stem.weight");
  CHECK(tensor(store, "backbone.stage3.shortcut.weight").cols == 64);
  CHECK(tensor(store, "backbone.stage3.conv1.weight").cols == 64 * 9);
}

TEST_CASE("backbone: values equal the conv ops composed by hand") {
  ParamStore<double> store;
  std::mt19937_64 rng(2);
  BackboneConfig c = small_config();
  c.stage_channels = {4};
  const Backbone<double> net(store, "encoder", "b", c, rng);
  const ImageShape in{2, 6, 5};
  const M x = random_matrix(in.size(), 3, 3, 0, 1);
  Tape<double> t;
  auto p = [&](const std::string& name) { return t.param(store, tensor(store, "b." + name)); };
  const ImageShape half = conv2d_output_shape(in, {4, 3, 2, 1});  // 4x3x3
  const V xv = t.view(x);
  const ImageShape mid{4, 6, 5};  // the stem's output
  const V stem = group_norm_relu(conv2d(xv, p("stem.weight"), in, {4, 3, 1, 1}), p("stem.norm.scale"), p("stem.norm.bias"), mid, 2);
  const V a = group_norm_relu(conv2d(stem, p("stage0.conv1.weight"), mid, {4, 3, 2, 1}), p("stage0.conv1.norm.scale"),
                              p("stage0.conv1.norm.bias"), half, 2);
  const V main = group_norm(conv2d(a, p("stage0.conv2.weight"), half, {4, 3, 1, 1}), p("stage0.conv2.norm.scale"),
                            p("stage0.conv2.norm.bias"), half, 2);
  const V skip = group_norm(conv2d(stem, p("stage0.shortcut.weight"), mid, {4, 1, 2, 0}), p("stage0.shortcut.norm.scale"),
                            p("stage0.shortcut.norm.bias"), half, 2);
  const M expected = (main.value() + skip.value()).cwiseMax(0.0);
  const M y = net.forward(t, store, t.view(x), in).value();
  CHECK(y == expected);
  CHECK(y.maxCoeff() > 0);
}

TEST_CASE("jacobian: backbone with respect to the images and every parameter") {
  for (int variant = 0; variant < 3; ++variant) {
    BackboneConfig c = small_config();
    if (variant == 1) c.stem_channels = 0;
    if (variant == 2) c.stem_stride = 2;
    INFO("variant " << variant);
    ParamStore<double> store;
    std::mt19937_64 rng(4);
    const Backbone<double> net(store, "encoder", "backbone", c, rng);
    const ImageShape in{2, 6, 5};
    for (Index batch : {1, 2}) {
      const M x = random_matrix(in.size(), batch, 5, 0, 1);
      const ParamStore<double>& frozen = store;  // parameters as constants: the Jacobian in x alone
      expect_jacobian([&](Tape<double>& t, const Vars& v) { return net.forward(t, frozen, v[0], in); }, {x});
      expect_param_jacobian(store, [&](Tape<double>& t, ParamStore<double>& s) { return net.forward(t, s, t.constant(x), in); },
                            6);
    }
  }
}

TEST_CASE("jacobian: the adapter (spatial embedding, Linear, LayerNorm, tanh) in its feature map and parameters") {
  ParamStore<double> store;
  std::mt19937_64 rng(7);
  const ImageShape in{3, 2, 3};
  const SpatialAdapter<double> adapter(store, "encoder", "camera0", in, 2, 5, rng);
  CHECK(adapter.out_features() == 5);
  const M x = random_matrix(in.size(), 3, 8);
  const ParamStore<double>& constants = store;
  expect_jacobian([&](Tape<double>& t, const Vars& v) { return adapter.forward(t, constants, v[0]); }, {x});
  expect_param_jacobian(store, [&](Tape<double>& t, ParamStore<double>& s) { return adapter.forward(t, s, t.constant(x)); }, 9);
  Tape<double> t;
  const M y = adapter.forward(t, store, t.view(x)).value();
  CHECK(y.cwiseAbs().maxCoeff() < 1.0);  // tanh
  CHECK(y.cwiseAbs().maxCoeff() > 0.05);
}

TEST_CASE("jacobian: encoder with a backbone under two camera views and proprio") {
  ParamStore<double> store;
  std::mt19937_64 rng(10);
  EncoderConfig ec;
  ec.state_dim = 3;
  ec.cameras = {CameraSpec{"wrist_1", 2, 6, 5}, CameraSpec{"wrist_2", 2, 4, 4}};
  ec.state_features = 4;
  ec.image_features = 3;
  ec.num_masks = 2;
  ec.backbone = small_config();
  const Encoder<double> enc(store, "encoder", ec, rng);
  CHECK(enc.out_features() == 4 + 3 + 3);
  const M state = random_matrix(3, 2, 11), im1 = random_matrix(60, 2, 12, 0, 1), im2 = random_matrix(32, 2, 13, 0, 1);
  const ParamStore<double>& constants = store;
  expect_jacobian([&](Tape<double>& t, const Vars& v) { return enc.forward(t, constants, v[0], {v[1], v[2]}); },
                  {state, im1, im2});
  expect_param_jacobian(
      store, [&](Tape<double>& t, ParamStore<double>& s) { return enc.forward(t, s, t.constant(state), {t.constant(im1), t.constant(im2)}); },
      14);
  // The views are concatenated after the state: rows [4, 7) are camera 0's adapter, [7, 10) camera 1's.
  Tape<double> t;
  const M all = enc.forward(t, store, t.view(state), {t.view(im1), t.view(im2)}).value();
  const M other = random_matrix(32, 2, 15, 0, 1);
  const M changed = enc.forward(t, store, t.view(state), {t.view(im1), t.view(other)}).value();
  CHECK(all.topRows(7) == changed.topRows(7));
  CHECK((all.bottomRows(3) - changed.bottomRows(3)).cwiseAbs().maxCoeff() > 1e-6);
}

TEST_CASE("backbone and encoder: image b alone gives column b of the batch") {
  ParamStore<float> store;
  std::mt19937_64 rng(16);
  const EncoderConfig ec = two_view_config(5, "mock", 32);
  const Encoder<float> enc(store, "encoder", ec, rng);
  const Index batch = 6;
  const Mf state = Mf::Random(5, batch), im1 = (Mf::Random(3072, batch).array() + 1.f) / 2.f, im2 = Mf::Zero(3072, batch);
  Tape<float> t;
  const Mf all = enc.forward(t, store, t.view(state), {t.view(im1), t.view(im2)}).value();
  for (Index b : {Index(0), Index(4)}) {
    const Mf s1 = state.col(b), i1 = im1.col(b), i2 = im2.col(b);
    t.reset();
    const Mf one = enc.forward(t, store, t.view(s1), {t.view(i1), t.view(i2)}).value();
    INFO("image " << b);
    CHECK((one.col(0) - all.col(b)).cwiseAbs().maxCoeff() < 1e-5f);
  }
  CHECK((all.col(0) - all.col(1)).cwiseAbs().maxCoeff() > 1e-3f);  // the images matter
}

TEST_CASE("PolicyRunner acts from camera images through the backbone: batch 1 equals the batched mode") {
  ParamStore<float> store;
  std::mt19937_64 rng(23);
  const EncoderConfig ec = two_view_config(4, "mock", 16, 16, {8, 16});
  const Encoder<float> enc(store, "encoder", ec, rng);
  PolicyConfig pc;
  pc.trunk.hidden = {16};
  pc.action_dim = 3;
  const GaussianPolicy<float> pol(store, "actor", enc.out_features(), pc, rng);
  PolicyRunner<float> runner(enc, pol, store, 24);
  Observation obs;
  obs.state = Vector::Random(4);
  std::mt19937 bytes(25);
  obs.images = {std::vector<std::uint8_t>(768), std::vector<std::uint8_t>(768, 0)};  // the second: the paper's all-zero mock view
  for (auto& p : obs.images[0]) p = std::uint8_t(bytes() % 256);
  const VectorX<float> a = runner.act(obs, true);
  Mf image(768, 1), zero = Mf::Zero(768, 1);
  for (int p = 0; p < 768; ++p) image(p, 0) = float(obs.images[0][std::size_t(p)]) / 255.f;
  Tape<float> t;
  const Mf state = obs.state;
  const Mf batched = pol.mode(t, store, enc.forward(t, store, t.view(state), {t.view(image), t.view(zero)})).value();
  CHECK((batched.col(0) - a).cwiseAbs().maxCoeff() < 1e-6f);
  obs.images[0][0] ^= 0xff;  // the image reaches the action
  CHECK((runner.act(obs, true) - a).cwiseAbs().maxCoeff() > 0);
}

TEST_CASE("a frozen backbone takes no gradient, its adapter does, and it computes the same features") {
  M trainable_features;
  for (bool frozen : {false, true}) {
    INFO("frozen " << frozen);
    ParamStore<double> store;
    std::mt19937_64 rng(17);
    EncoderConfig ec;
    ec.state_dim = 2;
    ec.cameras = {CameraSpec{"wrist", 2, 6, 5}};
    ec.state_features = 3;
    ec.image_features = 4;
    ec.num_masks = 2;
    ec.backbone = small_config();
    ec.backbone->frozen = frozen;
    const Encoder<double> enc(store, "encoder", ec, rng);
    const M state = random_matrix(2, 3, 18), image = random_matrix(60, 3, 19, 0, 1);
    Tape<double> t;
    t.reset(GroupMask::all());
    const V z = enc.forward(t, store, t.view(state), {t.view(image)});
    t.backward(sum(z));
    double backbone_grad = 0, adapter_grad = 0;
    for (const auto& tn : store.group_at(0).tensors) {
      const double g = store.grad(ParamRef{0, tn.offset, tn.rows, tn.cols}).norm();
      (tn.name.rfind("backbone.", 0) == 0 ? backbone_grad : adapter_grad) += g;
    }
    CHECK(adapter_grad > 0);
    if (frozen) CHECK(backbone_grad == 0);
    else CHECK(backbone_grad > 0);
    // The same seed gives the same parameters and features, frozen or not.
    if (!frozen) trainable_features = z.value();
    else CHECK(z.value() == trainable_features);
  }
}

TEST_CASE("an encoder without a backbone is the spatial embedding and projection it always was") {
  // The camera path of the encoder before SpatialAdapter, built by hand with the same seed: the
  // same tensors in the same order and the same bits.
  EncoderConfig ec;
  ec.state_dim = 4;
  ec.cameras = {CameraSpec{"depth", 1, 16, 16}, CameraSpec{"rgb", 3, 8, 8}};
  ParamStore<float> store, by_hand;
  std::mt19937_64 rng(20), rng2(20);
  const Encoder<float> enc(store, "encoder", ec, rng);
  const Mlp<float> state(by_hand, "encoder", "state", 4, MlpConfig{{64}, true, Activation::Tanh, 0}, rng2);
  std::vector<SpatialEmbedding<float>> embeddings;
  std::vector<Mlp<float>> projections;
  for (std::size_t i = 0; i < ec.cameras.size(); ++i) {
    const CameraSpec& c = ec.cameras[i];
    const std::string name = "camera" + std::to_string(i);
    embeddings.emplace_back(by_hand, "encoder", name + ".embedding", c.channels, c.height, c.width, 8, rng2);
    projections.emplace_back(by_hand, "encoder", name + ".projection", embeddings.back().out_features(),
                             MlpConfig{{256}, true, Activation::Tanh, 0}, rng2);
  }
  REQUIRE(store.group_at(0).tensors.size() == by_hand.group_at(0).tensors.size());
  for (std::size_t i = 0; i < by_hand.group_at(0).tensors.size(); ++i)
    CHECK(store.group_at(0).tensors[i].name == by_hand.group_at(0).tensors[i].name);
  CHECK(store.values(0) == by_hand.values(0));
  const Mf s = Mf::Random(4, 3), d = (Mf::Random(256, 3).array() + 1.f) / 2.f, rgb = (Mf::Random(192, 3).array() + 1.f) / 2.f;
  Tape<float> t, u;
  const Mf z = enc.forward(t, store, t.view(s), {t.view(d), t.view(rgb)}).value();
  const Var<float> parts[] = {state.forward(u, by_hand, u.view(s)),
                              projections[0].forward(u, by_hand, embeddings[0].forward(u, by_hand, u.view(d))),
                              projections[1].forward(u, by_hand, embeddings[1].forward(u, by_hand, u.view(rgb)))};
  const Mf expected = concat_rows({concat_rows({parts[0], parts[1]}), parts[2]}).value();
  CHECK(z == expected);
}

TEST_CASE("encoder with a backbone: forward + backward and batch-1 forward allocate nothing after warm-up") {
  ParamStore<float> store;
  std::mt19937_64 rng(21);
  const EncoderConfig ec = two_view_config(7, "wrist_2", 32, 32, {8, 16, 16, 32});
  const Encoder<float> enc(store, "encoder", ec, rng);
  const Index batch = 5;
  const Mf state = Mf::Random(7, batch), im1 = Mf::Random(3072, batch), im2 = Mf::Random(3072, batch);
  const Mf s1 = state.col(0), i1 = im1.col(0), i2 = im2.col(0);
  Tape<float> train, act;
  std::vector<Var<float>> images(2), image(2);  // kept: a vector built per call would allocate
  float loss = 0, out = 0;
  auto update = [&] {
    store.zero_grad(0);
    train.reset(GroupMask::all());
    images[0] = train.view(im1);
    images[1] = train.view(im2);
    const Var<float> l = mean(enc.forward(train, store, train.view(state), images));
    train.backward(l);
    loss = l.value()(0, 0);
  };
  auto forward1 = [&] {
    act.reset();
    image[0] = act.view(i1);
    image[1] = act.view(i2);
    out = enc.forward(act, store, act.view(s1), image).value().sum();
  };
  update();
  update();
  forward1();
  forward1();
  CHECK(allocations_during([&] {
          for (int i = 0; i < 3; ++i) {
            update();
            forward1();
          }
        }) == 0);
  CHECK(std::isfinite(loss));
  CHECK(std::isfinite(out));
  CHECK(store.grad(tensor(store, "backbone.stem.weight")).cwiseAbs().maxCoeff() > 0);  // the backward pass reached the stem
}

TEST_CASE("bad backbone and encoder configurations throw std::invalid_argument saying what is wrong") {
  ParamStore<float> store;
  std::mt19937_64 rng(22);
  auto backbone_message = [&](auto edit) {
    BackboneConfig c;
    edit(c);
    return invalid_argument_message([&] { Backbone<float>(store, "encoder", "bad", c, rng); });
  };
  expect_message(backbone_message([](BackboneConfig& c) { c.stage_channels.clear(); }), {"Backbone 'bad'", "at least one stage"});
  expect_message(backbone_message([](BackboneConfig& c) { c.stage_channels = {16, 0}; }), {"Backbone 'bad'", "width must be positive"});
  expect_message(backbone_message([](BackboneConfig& c) { c.stage_channels = {16, 20}; }), {"8 GroupNorm groups do not divide width 20"});
  expect_message(backbone_message([](BackboneConfig& c) { c.stem_channels = 12; }), {"do not divide width 12"});
  expect_message(backbone_message([](BackboneConfig& c) { c.stem_channels = -1; }), {"stem_channels"});
  expect_message(backbone_message([](BackboneConfig& c) { c.stem_stride = 3; }), {"stem_stride must be 1 or 2"});
  expect_message(backbone_message([](BackboneConfig& c) { c.groups = 0; }), {"groups must be positive"});
  expect_message(backbone_message([](BackboneConfig& c) { c.in_channels = 0; }), {"in_channels must be positive"});
  CHECK(store.num_values() == 0);  // nothing registered by a configuration that was refused

  const Backbone<float> net(store, "encoder", "good", BackboneConfig{}, rng);
  Tape<float> t;
  const Mf gray = Mf::Random(64 * 64, 1);
  expect_message(invalid_argument_message([&] { net.forward(t, store, t.view(gray), {1, 64, 64}); }),
         {"Backbone", "1x64x64", "1 channels", "expects 3"});
  const Mf rgb = Mf::Random(3 * 64 * 64, 1);
  expect_message(invalid_argument_message([&] { net.forward(t, store, t.view(rgb), {3, 32, 32}); }), {"conv2d", "12288x1", "3x32x32"});

  EncoderConfig ec;
  ec.state_dim = 3;
  ec.backbone = BackboneConfig{};
  expect_message(invalid_argument_message([&] { Encoder<float>(store, "enc1", ec, rng); }), {"Encoder", "backbone needs at least one camera"});
  ec.cameras = {CameraSpec{"depth", 1, 16, 16}};
  expect_message(invalid_argument_message([&] { Encoder<float>(store, "enc2", ec, rng); }),
         {"Encoder", "camera 'depth' has 1 channels", "backbone expects 3"});
  ec.cameras = {CameraSpec{"rgb", 3, 16, 16}};
  ec.image_features = 0;
  expect_message(invalid_argument_message([&] { Encoder<float>(store, "enc3", ec, rng); }), {"SpatialAdapter 'camera0'", "features"});
}
