// The body of a probe translation unit; PROBE_NS names its namespace (avx512_tu, baseline_tu).
#include "probe.hpp"

namespace probe::PROBE_NS {

Sizes sizes() { return {sizeof(cider::Gemm<float>), sizeof(cider::Tape<float>), sizeof(cider::Rlpd<float>)}; }

Computed compute() {
  Computed out;
#ifdef __AVX512F__
  out.compiled_with_avx512 = true;
#else
  out.compiled_with_avx512 = false;
#endif
  out.kernel = cider::Gemm<float>::kernel_for(64, 64, 64);
  using Gemm = cider::Gemm<float>;
  Gemm gemm;
  const std::vector<ProductCase> cases = product_cases();
  for (int c = 0; c < int(cases.size()); ++c) {
    const ProductCase& p = cases[c];
    std::vector<float> a(std::size_t(p.m) * p.k), b(std::size_t(p.k) * p.n), result(std::size_t(p.m) * p.n);
    for (std::size_t i = 0; i < a.size(); ++i) a[i] = input(c, 0, std::int64_t(i));
    for (std::size_t i = 0; i < b.size(); ++i) b[i] = input(c, 1, std::int64_t(i));
    for (std::size_t i = 0; i < result.size(); ++i) result[i] = input(c, 2, std::int64_t(i));
    gemm.run(Gemm::Map(result.data(), p.m, p.n), Gemm::ConstMap(a.data(), p.trans_a ? p.k : p.m, p.trans_a ? p.m : p.k), p.trans_a,
             Gemm::ConstMap(b.data(), p.trans_b ? p.n : p.k, p.trans_b ? p.k : p.n), p.trans_b, p.accumulate);
    out.products.push_back(std::move(result));
  }
  out.learner = learner_trace<float>();
  return out;
}

}  // namespace probe::PROBE_NS
