// libFuzzer harness: an archive directory (manifest and .npy files, as a bundle, see
// fuzz_input.hpp) loaded by load_archive. An accepted archive must hold a valid observation spec
// and finite transitions, and must save and load again unchanged.
#include "fixtures.hpp"
#include "fuzz_input.hpp"

#include <cmath>

using namespace cider;
namespace fs = std::filesystem;

namespace {

void check_accepted(const Archive& a) {
  const ReplayBuffer& b = a.transitions;
  try {
    check_observation_spec(b.spec(), "accepted archive");
  } catch (const std::invalid_argument& e) {
    fuzz::finding(std::string("an accepted archive has an invalid spec: ") + e.what());
  }
  if (b.size() <= 0 || b.size() > b.capacity() || b.action_dim() < 1 || b.action_dim() > kMaxActionDim)
    fuzz::finding("an accepted archive has size " + std::to_string(b.size()) + " and action_dim " + std::to_string(b.action_dim()));
  for (Eigen::Index i = 0; i < b.size(); ++i)
    if (!b.states().col(i).allFinite() || !b.actions().col(i).allFinite() || !std::isfinite(b.rewards()(i)))
      fuzz::finding("an accepted archive holds NaN or Inf");

  const fs::path copy = fuzz::fresh_directory("archive-copy") / "a";
  save_archive(a, copy);
  const Archive again = load_archive(copy);
  if (again.task != a.task || again.transitions.size() != b.size() || again.transitions.states() != b.states() ||
      again.transitions.actions() != b.actions() || again.transitions.rewards() != b.rewards())
    fuzz::finding("an accepted archive changed through save_archive and load_archive");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path dir = fuzz::unpack(data, size, "archive");
  try {
    check_accepted(load_archive(dir));
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
