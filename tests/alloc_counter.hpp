#pragma once
// For a test executable that checks "no heap allocation after warm-up": include it before any
// other header. Eigen's own allocations are trapped with EIGEN_RUNTIME_NO_MALLOC (a failed Eigen
// assertion throws), every other allocation is counted by the replacement operator new in
// g_allocations; allocations_during(body) counts them while body runs. It defines the replaceable operator new and delete, so only one translation unit
// of an executable may include it.
#include <stdexcept>
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) \
  if (!(x)) throw std::runtime_error("Eigen assertion: " #x)

#include <Eigen/Core>

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
// GCC 12 sees the malloc inside operator new and the free inside operator delete once both are
// inlined into std::allocator, and warns of a mismatch that is not one.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

namespace {
// Counts operator-new calls and forbids Eigen heap allocation while `body` runs.
template <class Body>
long allocations_during(Body&& body) {
  const long before = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  try {
    body();
  } catch (...) {
    Eigen::internal::set_is_malloc_allowed(true);
    throw;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  return g_allocations.load() - before;
}
}  // namespace
