// libFuzzer harness: a checkpoint (manifest and .npy files, as a bundle, see fuzz_input.hpp)
// restored into a model, its Adam and a replay buffer. The restore is all-or-nothing: when it
// throws, every parameter, moment, counter and transition must be as before; when it succeeds,
// the restored values must keep the live objects' invariants.
#include "fixtures.hpp"
#include "fuzz_input.hpp"

#include <cmath>
#include <cstring>

using namespace cider;
namespace fs = std::filesystem;

namespace {

// Every value the restore may change, as bytes, to compare before and after.
std::string snapshot(const fuzz::CheckpointTarget& t) {
  std::string s;
  const auto put = [&s](const void* p, std::size_t n) { s.append(static_cast<const char*>(p), n); };
  for (int g = 0; g < t.store.num_groups(); ++g) put(t.store.values(g).data(), std::size_t(t.store.values(g).size()) * sizeof(float));
  for (const auto& st : t.adam->state()) {
    put(st.m.data(), std::size_t(st.m.size()) * sizeof(float));
    put(st.v.data(), std::size_t(st.v.size()) * sizeof(float));
  }
  const long long steps = t.adam->steps();
  const double lr = t.adam->config().lr;
  put(&steps, sizeof steps);
  put(&lr, sizeof lr);
  const ReplayBuffer& b = t.buffer;
  const long long counters[] = {b.size(), b.cursor(), b.total_added(), b.capacity()};
  put(counters, sizeof counters);
  put(b.states().data(), std::size_t(b.states().size()) * sizeof(float));
  put(b.next_states().data(), std::size_t(b.next_states().size()) * sizeof(float));
  put(b.actions().data(), std::size_t(b.actions().size()) * sizeof(float));
  put(b.rewards().data(), std::size_t(b.rewards().size()) * sizeof(float));
  for (const auto& img : b.images()) put(img.data(), std::size_t(img.size()));
  for (const auto* flags : {&b.terminated(), &b.truncated(), &b.intervened()}) put(flags->data(), std::size_t(flags->size()));
  return s;
}

void check_invariants(const fuzz::CheckpointTarget& t) {
  const ReplayBuffer& b = t.buffer;
  if (b.size() < 0 || b.size() > b.capacity() || b.cursor() < 0 || b.cursor() >= b.capacity() || b.total_added() < b.size())
    fuzz::finding("restored replay counters break the ring's invariants");
  for (Eigen::Index i = 0; i < b.size(); ++i)
    if (!b.states().col(i).allFinite() || !b.next_states().col(i).allFinite() || !b.actions().col(i).allFinite() ||
        !std::isfinite(b.rewards()(i)))
      fuzz::finding("a restored transition holds NaN or Inf");
  if (t.adam->steps() < 0 || !(t.adam->config().lr > 0 && t.adam->config().lr <= 1)) fuzz::finding("restored Adam settings out of range");
  for (const auto& st : t.adam->state())
    if (!st.m.allFinite() || !st.v.allFinite() || (st.v.array() < 0).any()) fuzz::finding("restored Adam moments out of range");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path dir = fuzz::unpack(data, size, "checkpoint");
  static fuzz::CheckpointTarget target(0.5f);
  const std::string before = snapshot(target);
  try {
    target.load(dir);
  } catch (const std::runtime_error&) {
    if (snapshot(target) != before) fuzz::finding("a failed restore changed the target");
    return 0;
  } catch (const std::invalid_argument&) {
    if (snapshot(target) != before) fuzz::finding("a failed restore changed the target");
    return 0;
  }
  check_invariants(target);
  target = fuzz::CheckpointTarget(0.5f);  // the next input starts from the same target
  return 0;
}
