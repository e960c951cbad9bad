// libFuzzer harness: a teacher cache (manifest and .npy files, as a bundle, see fuzz_input.hpp)
// loaded against two fixed archives. A refused or stale cache leaves the loaded one untouched; an
// accepted one has the archives' shapes and finite values (a network's outputs), and drift() over
// it must run without reading out of bounds.
#include "fixtures.hpp"
#include "fuzz_input.hpp"

using namespace cider;
namespace fs = std::filesystem;

namespace {

struct World {
  std::vector<Archive> archives = fuzz::fixture_archives();
  ActorCritic<float> model{fuzz::fixture_spec(), fuzz::kFixtureActionDim, fuzz::fixture_model_config(), 3};
  TeacherCache<float> cache;
  World() { cache.build(model.encoder, model.policy, model.store, archives, fuzz::kFixtureTeacherHash); }
};

bool same(const TeacherCache<float>& a, const TeacherCache<float>& b) {
  if (a.hash() != b.hash() || a.tasks().size() != b.tasks().size()) return false;
  for (std::size_t i = 0; i < a.tasks().size(); ++i)
    if (a.tasks()[i].mean != b.tasks()[i].mean || a.tasks()[i].log_std != b.tasks()[i].log_std) return false;
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static World world;
  const fs::path dir = fuzz::unpack(data, size, "teacher_cache");
  TeacherCache<float> cache = world.cache;
  bool loaded = false;
  try {
    loaded = cache.load(dir, fuzz::kFixtureTeacherHash, world.archives);
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  if (!loaded) {
    if (!same(cache, world.cache)) fuzz::finding("a refused or stale teacher cache changed the loaded one");
    return 0;
  }
  for (std::size_t i = 0; i < world.archives.size(); ++i) {
    const auto& t = cache.tasks().at(i);
    if (t.mean.rows() != fuzz::kFixtureActionDim || t.mean.cols() != world.archives[i].transitions.size() ||
        t.log_std.rows() != t.mean.rows() || t.log_std.cols() != t.mean.cols())
      fuzz::finding("an accepted teacher cache does not have the archives' shapes");
    if (!t.mean.allFinite() || !t.log_std.allFinite()) fuzz::finding("an accepted teacher cache holds NaN or Inf");
  }
  cache.drift(world.model.encoder, world.model.policy, world.model.store, world.archives);
  return 0;
}
