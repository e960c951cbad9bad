// Convolutional ops (autodiff/conv.hpp) on a small ResNet-style backbone over 64x64 RGB images:
// 4 stages, 3 -> 16 -> 32 -> 64 -> 128 channels, each [stride-2 3x3 conv -> GroupNorm(8) + ReLU = h;
// 3x3 conv -> GroupNorm(8) = r; relu(h + r) (add_relu)], convolutions without bias (a normalisation
// follows), output 128 x 4 x 4. Forward alone (nothing trainable: a frozen backbone, or act()),
// and forward + backward of mean(output) into every parameter, at batch 256 and batch 1.
// benchmarks/torch_conv_reference.py times the same network in PyTorch.
// Run on one core: taskset -c 0 ./build/benchmarks/bench_conv --benchmark_min_time=0.2
// (--benchmark_filter=Backbone for the network alone).
#include "cider/autodiff/conv.hpp"
#include "cider/nn/linear.hpp"

#include <benchmark/benchmark.h>

#include <random>
#include <vector>

using namespace cider;
using Mf = Matrix<float>;

namespace {

constexpr int kGroups = 8;
const ImageShape kInput{3, 64, 64};

struct Backbone {
  ParamStore<float> store;
  std::vector<ParamRef> conv, gamma, beta;
  double forward_flops = 0;  // multiply-adds x 2 of the convolutions, per image

  Backbone() {
    std::mt19937_64 rng(1);
    ImageShape s = kInput;
    for (int stage = 0; stage < 4; ++stage) {
      const int c = 16 << stage;
      for (int j = 0; j < 2; ++j) {
        const int in = j == 0 ? s.channels : c;
        const std::string name = "s" + std::to_string(stage) + "c" + std::to_string(j);
        conv.push_back(store.add("encoder", name + ".w", c, in * 9));
        init_uniform(store, conv.back(), 1.f / std::sqrt(float(in * 9)), rng);
        gamma.push_back(store.add("encoder", name + ".g", c, 1));
        store.value(gamma.back()).setOnes();
        beta.push_back(store.add("encoder", name + ".b", c, 1));
        const ImageShape o = conv2d_output_shape(s, Conv2dSpec{c, 3, j == 0 ? 2 : 1, 1});
        forward_flops += 2.0 * o.size() * in * 9;
        s = o;
      }
    }
  }

  // Store: const ParamStore (nothing trainable) or ParamStore (the tape's mask decides).
  template <class Store>
  Var<float> forward(Tape<float>& t, Store& params, Var<float> x) const {
    ImageShape s = kInput;
    for (int stage = 0; stage < 4; ++stage) {
      const int c = 16 << stage;
      const Conv2dSpec down{c, 3, 2, 1}, same{c, 3, 1, 1};
      const ImageShape o = conv2d_output_shape(s, down);
      const int i = 2 * stage;
      const Var<float> h =
          group_norm_relu(conv2d(x, t.param(params, conv[i]), s, down), t.param(params, gamma[i]), t.param(params, beta[i]), o, kGroups);
      const Var<float> r = group_norm(conv2d(h, t.param(params, conv[i + 1]), o, same), t.param(params, gamma[i + 1]),
                                      t.param(params, beta[i + 1]), o, kGroups);
      x = add_relu(h, r);
      s = o;
    }
    return x;
  }
};

void set_counters(benchmark::State& state, double flops) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["images/s"] = benchmark::Counter(double(state.range(0)), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_BackboneForward(benchmark::State& state) {
  const Backbone net;
  const Eigen::Index batch = state.range(0);
  const Mf images = Mf::Random(kInput.size(), batch);
  Tape<float> tape;
  auto run = [&] {
    tape.reset();  // nothing trainable
    const Var<float> y = net.forward(tape, net.store, tape.view(images));
    benchmark::DoNotOptimize(y.value().data());
  };
  run();  // warm-up: the nodes' buffers
  for (auto _ : state) run();
  set_counters(state, net.forward_flops * double(batch));
}
BENCHMARK(BM_BackboneForward)->Arg(256)->Arg(1)->Unit(benchmark::kMillisecond);

// Backward: dW of every convolution and dX of all but the first (the images take no gradient),
// about 2x the forward's FLOPs minus the first convolution's dX.
void BM_BackboneForwardBackward(benchmark::State& state) {
  Backbone net;
  const Eigen::Index batch = state.range(0);
  const Mf images = Mf::Random(kInput.size(), batch);
  Tape<float> tape;
  auto run = [&] {
    net.store.zero_grad(0);
    tape.reset(GroupMask::all());
    tape.backward(mean(net.forward(tape, net.store, tape.view(images))));
    benchmark::DoNotOptimize(net.store.grads(0).data());
  };
  run();  // warm-up; and the parameters really take gradients
  if (!(net.store.grads(0).cwiseAbs().maxCoeff() > 0)) state.SkipWithError("no gradient reached the parameters");
  for (auto _ : state) run();
  const double first_conv = 2.0 * 16 * 32 * 32 * 27;
  set_counters(state, (3 * net.forward_flops - first_conv) * double(batch));
}
BENCHMARK(BM_BackboneForwardBackward)->Arg(256)->Arg(1)->Unit(benchmark::kMillisecond);

// The backbone's eight convolutions one by one at batch 256 (arg: 0-7, stage = arg / 2, stride 2
// for even args), forward alone and backward alone (dW, and dX but for the first), to see where
// the time goes. GFLOP/s counts the convolution's multiply-adds x 2 (x 2 for dW + dX).
struct ConvLayer {
  ImageShape in;
  Conv2dSpec spec;
  explicit ConvLayer(int i) {
    const int stage = i / 2, c = 16 << stage;
    const bool down = i % 2 == 0;
    in = down ? ImageShape{i == 0 ? 3 : c / 2, 64 >> stage, 64 >> stage} : ImageShape{c, 32 >> stage, 32 >> stage};
    spec = {c, 3, down ? 2 : 1, 1};
  }
  double flops(Eigen::Index batch) const {
    return 2.0 * double(conv2d_output_shape(in, spec).size()) * in.channels * 9 * double(batch);
  }
};

void BM_ConvForward(benchmark::State& state) {
  const ConvLayer l(int(state.range(0)));
  const Eigen::Index batch = 256;
  const Mf x = Mf::Random(l.in.size(), batch), w = Mf::Random(l.spec.out_channels, l.in.channels * 9) * 0.1f;
  Tape<float> tape;
  auto run = [&] {
    tape.reset();
    benchmark::DoNotOptimize(conv2d(tape.view(x), tape.view(w), l.in, l.spec).value().data());
  };
  run();
  for (auto _ : state) run();
  state.SetLabel(l.in.str() + " s" + std::to_string(l.spec.stride) + " -> " + std::to_string(l.spec.out_channels));
  state.counters["GFLOP/s"] = benchmark::Counter(l.flops(batch) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_ConvForward)->DenseRange(0, 7)->Unit(benchmark::kMillisecond);

void BM_ConvBackward(benchmark::State& state) {
  const ConvLayer l(int(state.range(0)));
  const Eigen::Index batch = 256;
  const Mf x = Mf::Random(l.in.size(), batch), w = Mf::Random(l.spec.out_channels, l.in.channels * 9) * 0.1f;
  const Mf seed = Mf::Random(conv2d_output_shape(l.in, l.spec).size(), batch);
  Tape<float> tape;
  const Var<float> xv = state.range(0) == 0 ? tape.view(x) : tape.variable(x);  // the images take no gradient
  const Var<float> y = conv2d(xv, tape.variable(w), l.in, l.spec);
  tape.backward(y, seed);
  for (auto _ : state) {
    tape.backward(y, seed);
    benchmark::DoNotOptimize(tape.grad(xv).data());
  }
  state.SetLabel(l.in.str() + " s" + std::to_string(l.spec.stride) + " -> " + std::to_string(l.spec.out_channels));
  state.counters["GFLOP/s"] =
      benchmark::Counter(l.flops(batch) * (state.range(0) == 0 ? 1 : 2) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_ConvBackward)->DenseRange(0, 7)->Unit(benchmark::kMillisecond);

void BM_GroupNormRelu16x32x32(benchmark::State& state) {
  const ImageShape s{16, 32, 32};
  const Eigen::Index batch = state.range(0);
  const Mf x = Mf::Random(s.size(), batch), g = Mf::Ones(16, 1), b = Mf::Zero(16, 1);
  Tape<float> tape;
  for (auto _ : state) {
    tape.reset();
    benchmark::DoNotOptimize(group_norm_relu(tape.view(x), tape.view(g), tape.view(b), s, kGroups).value().data());
  }
  set_counters(state, 0);
}
BENCHMARK(BM_GroupNormRelu16x32x32)->Arg(256)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
