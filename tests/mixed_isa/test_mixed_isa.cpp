// Issue 12: translation units built with different instruction sets, linked into one program,
// must agree on cider's classes (one definition each), and each must compute correctly with
// them. probe_avx512.cpp is built with AVX-512, probe_baseline.cpp for plain x86-64, this file
// with the compiler's default flags (tests/CMakeLists.txt).
#include <doctest/doctest.h>

#include "probe.hpp"

#include <cmath>
#include <limits>

namespace {

// Largest error of the product c (from a probe) against the double-precision product, in units
// of its tolerance, (k + 2) float epsilons of sum_p |op(A)_ip op(B)_pj| + |C0_ij|.
double worst_error(int index, const probe::ProductCase& p, const std::vector<float>& c) {
  auto op_a = [&](std::int64_t i, std::int64_t q) {
    return double(probe::input(index, 0, p.trans_a ? q + i * p.k : i + q * p.m));
  };
  auto op_b = [&](std::int64_t q, std::int64_t j) {
    return double(probe::input(index, 1, p.trans_b ? j + q * p.n : q + j * p.k));
  };
  const double eps = std::numeric_limits<float>::epsilon() * (p.k + 2);
  double worst = 0;
  for (int j = 0; j < p.n; ++j)
    for (int i = 0; i < p.m; ++i) {
      const double c0 = p.accumulate ? double(probe::input(index, 2, i + std::int64_t(j) * p.m)) : 0.0;
      double sum = c0, magnitude = std::abs(c0);
      for (int q = 0; q < p.k; ++q) {
        sum += op_a(i, q) * op_b(q, j);
        magnitude += std::abs(op_a(i, q) * op_b(q, j));
      }
      const double err = std::abs(double(c[i + std::size_t(j) * p.m]) - sum);
      worst = std::isnan(err) ? std::numeric_limits<double>::infinity() : std::max(worst, err / (eps * magnitude + 1e-30));
    }
  return worst;
}

void check_products(const probe::Computed& computed) {
  const std::vector<probe::ProductCase> cases = probe::product_cases();
  REQUIRE(computed.products.size() == cases.size());
  for (int c = 0; c < int(cases.size()); ++c) {
    const probe::ProductCase& p = cases[c];
    INFO("m=" << p.m << " n=" << p.n << " k=" << p.k << " trans_a=" << p.trans_a << " trans_b=" << p.trans_b
              << " accumulate=" << p.accumulate);
    REQUIRE(computed.products[c].size() == std::size_t(p.m) * p.n);
    CHECK(worst_error(c, p, computed.products[c]) <= 1.0);
  }
}

// Entry-by-entry agreement of two learner traces, relative to 1 + |reference| (float against
// double differ by about 2e-7 here).
void check_learner(const std::vector<double>& trace, const std::vector<double>& reference, double tolerance) {
  REQUIRE(trace.size() == reference.size());
  for (std::size_t i = 0; i < trace.size(); ++i) {
    INFO("entry " << i << ": " << trace[i] << " against " << reference[i]);
    CHECK(std::abs(trace[i] - reference[i]) <= tolerance * (1 + std::abs(reference[i])));
  }
}

bool cpu_runs_avx512() { return __builtin_cpu_supports("avx512f"); }

}  // namespace

TEST_CASE("units built with and without AVX-512 agree on the size of Gemm, Tape and Rlpd") {
  const probe::Sizes avx512 = probe::avx512_tu::sizes(), baseline = probe::baseline_tu::sizes();
  CHECK(avx512.gemm == baseline.gemm);
  CHECK(avx512.tape == baseline.tape);
  CHECK(avx512.rlpd == baseline.rlpd);
  CHECK(baseline.gemm == sizeof(cider::Gemm<float>));
}

TEST_CASE("the unit built without AVX-512 computes products and learner steps correctly") {
  const probe::Computed baseline = probe::baseline_tu::compute();
  CHECK_FALSE(baseline.compiled_with_avx512);
  // The kernel is chosen at run time, not by the unit's flags.
  CHECK((baseline.kernel == cider::GemmKernel::avx512) == cpu_runs_avx512());
  check_products(baseline);
  check_learner(baseline.learner, probe::learner_trace<double>(), 1e-5);
}

TEST_CASE("the unit built with AVX-512 computes the same as the one without") {
  if (!cpu_runs_avx512()) {
    MESSAGE("this CPU has no AVX-512: probe_avx512.cpp cannot run here");
    return;
  }
  const probe::Computed avx512 = probe::avx512_tu::compute(), baseline = probe::baseline_tu::compute();
  CHECK(avx512.compiled_with_avx512);
  CHECK(avx512.kernel == cider::GemmKernel::avx512);
  check_products(avx512);
  // Both units' products ran the one AVX-512 kernel, chosen by the CPU and not by their flags.
  CHECK(avx512.products == baseline.products);
  check_learner(avx512.learner, probe::learner_trace<double>(), 1e-5);
  check_learner(avx512.learner, baseline.learner, 1e-5);
}
