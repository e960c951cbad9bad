// The encoder's modules for camera images: nn/backbone.hpp's Backbone with its default
// configuration (3x3 stem of 16, stages of 16, 32, 64, 128 channels, each a basic block
// conv3x3 s2 -> GN -> ReLU -> conv3x3 -> GN plus a conv1x1 s2 -> GN shortcut, GroupNorm(8)) on
// 64x64 RGB images, output 128 x 4 x 4; and the visual adapter (SpatialAdapter: 8 masks over that
// feature map, Linear(256), LayerNorm, tanh). Forward alone (nothing trainable: the frozen backbone
// of the paper, or act()) and forward + backward of mean(output) into every parameter (the input
// takes no gradient), at batch 256 and batch 1. benchmarks/torch_conv_reference.py --net backbone
// (--net adapter) times the same networks in PyTorch.
// Run on one core: taskset -c 1 ./build/benchmarks/bench_backbone --benchmark_min_time=0.5
#include "cider/nn/backbone.hpp"
#include "cider/nn/spatial_embedding.hpp"

#include <benchmark/benchmark.h>

#include <random>

using namespace cider;
using Mf = Matrix<float>;

namespace {

const ImageShape kImage{3, 64, 64};

struct BackboneNet {
  ParamStore<float> store;
  Backbone<float> net;
  BackboneNet() {
    std::mt19937_64 rng(1);
    net = Backbone<float>(store, "encoder", "backbone", BackboneConfig{}, rng);
  }
  template <class Store>
  Var<float> forward(Tape<float>& t, Store& s, Var<float> x) const {
    return net.forward(t, s, x, kImage);
  }
  ImageShape input() const { return kImage; }
};

struct AdapterNet {
  ParamStore<float> store;
  ImageShape features = BackboneNet().net.output_shape(kImage);  // 128 x 4 x 4
  SpatialAdapter<float> adapter;
  AdapterNet() {
    std::mt19937_64 rng(2);
    adapter = SpatialAdapter<float>(store, "encoder", "camera0", features, 8, 256, rng);
  }
  template <class Store>
  Var<float> forward(Tape<float>& t, Store& s, Var<float> x) const {
    return adapter.forward(t, s, x);
  }
  ImageShape input() const { return features; }
};

template <class Net>
void BM_Forward(benchmark::State& state) {
  const Net n;
  const Eigen::Index batch = state.range(0);
  const Mf x = (Mf::Random(n.input().size(), batch).array() + 1.f) / 2.f;
  Tape<float> tape;
  auto run = [&] {
    tape.reset();
    benchmark::DoNotOptimize(n.forward(tape, n.store, tape.view(x)).value().data());
  };
  run();  // warm-up: the nodes' buffers
  for (auto _ : state) run();
  state.counters["images/s"] = benchmark::Counter(double(batch), benchmark::Counter::kIsIterationInvariantRate);
}

template <class Net>
void BM_ForwardBackward(benchmark::State& state) {
  Net n;
  const Eigen::Index batch = state.range(0);
  const Mf x = (Mf::Random(n.input().size(), batch).array() + 1.f) / 2.f;
  Tape<float> tape;
  auto run = [&] {
    n.store.zero_grad(0);
    tape.reset(GroupMask::all());
    tape.backward(mean(n.forward(tape, n.store, tape.view(x))));
    benchmark::DoNotOptimize(n.store.grads(0).data());
  };
  run();
  if (!(n.store.grads(0).cwiseAbs().maxCoeff() > 0)) state.SkipWithError("no gradient reached the parameters");
  for (auto _ : state) run();
  state.counters["images/s"] = benchmark::Counter(double(batch), benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK_TEMPLATE(BM_Forward, BackboneNet)->Arg(256)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_ForwardBackward, BackboneNet)->Arg(256)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_Forward, AdapterNet)->Arg(256)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_ForwardBackward, AdapterNet)->Arg(256)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
