#pragma once
// What one translation unit sees of cider's classes and computes with them. test_mixed_isa links
// two such units, built with and without AVX-512, into one binary (see tests/CMakeLists.txt).
#include "cider/algo/rlpd.hpp"

#include <cstddef>
#include <cstdint>
#include <tuple>
#include <vector>

namespace probe {

struct Sizes {
  std::size_t gemm, tape, rlpd;
};

struct ProductCase {
  int m, n, k;
  bool trans_a, trans_b, accumulate;
};

// Shapes on and off the kernel's tile sizes, small and blocked (k > 320), with every transpose
// combination, overwriting and accumulating.
inline std::vector<ProductCase> product_cases() {
  std::vector<ProductCase> cases;
  for (const auto& [m, n, k] : {std::tuple{5, 7, 9}, std::tuple{33, 13, 70}, std::tuple{64, 64, 64}, std::tuple{70, 29, 400}})
    for (const bool ta : {false, true})
      for (const bool tb : {false, true})
        for (const bool acc : {false, true}) cases.push_back({m, n, k, ta, tb, acc});
  return cases;
}

// Entry i of operand `which` (0: A, 1: B, 2: the C that an accumulating product adds to) of
// case `c`: a multiple of 1/1024 in [-1, 1], exact in float and double.
inline float input(int c, int which, std::int64_t i) {
  std::uint64_t h = std::uint64_t(i) * 0x9e3779b97f4a7c15ULL + std::uint64_t(c * 3 + which) * 0xbf58476d1ce4e5b9ULL;
  h ^= h >> 31;
  return float(int(h % 2049) - 1024) / 1024.f;
}

// Losses and temperature after each of three learner steps of a small RLPD learner (batch 32,
// hidden layers of 32: most products take Gemm's blocked path) on fixed data.
template <class T>
std::vector<double> learner_trace() {
  constexpr int kObs = 8, kAct = 2;
  cider::RlpdConfig config;
  config.batch_size = 32;
  config.model.trunk_features = 16;
  config.model.actor_trunk.hidden = {32, 32};
  config.model.critic_mlp.hidden = {32, 32};
  const cider::ObservationSpec spec{kObs, {}};
  cider::Rlpd<T> learner(spec, kAct, config, 5);
  cider::ReplayBuffer online(spec, kAct, 200), demo(spec, kAct, 200);
  for (int i = 0; i < 200; ++i) {
    cider::Observation o{cider::Vector(kObs), {}}, next{cider::Vector(kObs), {}};
    cider::Vector a(kAct);
    for (int d = 0; d < kObs; ++d) o.state(d) = input(i, 0, d), next.state(d) = input(i, 1, d);
    for (int d = 0; d < kAct; ++d) a(d) = 0.9f * input(i, 2, d);
    (i % 2 ? online : demo).add(o, a, input(i, 3, 0), next, i % 10 == 0, false, false);
  }
  std::vector<double> trace;
  for (int step = 0; step < 3; ++step) {
    const cider::RlpdStats s = learner.step(online, demo);
    trace.insert(trace.end(), {s.critic_loss, s.actor_loss, s.temperature});
  }
  return trace;
}

struct Computed {
  bool compiled_with_avx512;                 // __AVX512F__ in the unit
  cider::GemmKernel kernel;                  // Gemm<float>::kernel_for(64, 64, 64) at run time
  std::vector<std::vector<float>> products;  // C of each product_cases() entry
  std::vector<double> learner;               // learner_trace<float>()
};

// One pair per translation unit: probe_avx512.cpp and probe_baseline.cpp.
namespace avx512_tu {
Sizes sizes();
Computed compute();
}  // namespace avx512_tu
namespace baseline_tu {
Sizes sizes();
Computed compute();
}  // namespace baseline_tu

}  // namespace probe
