// Writes the seed corpora: valid inputs for every harness, made from the fixtures, into
// <out>/<harness>/ (fuzz/corpus in the repository; re-run after a format change):
//   fuzz_make_seeds fuzz/corpus
#include "cider/continual/continual_config_json.hpp"
#include "cider/continual/teacher_distillation.hpp"
#include "fixtures.hpp"
#include "fuzz_input.hpp"

#include <iostream>

using namespace cider;
namespace fs = std::filesystem;

namespace {

void write_seed(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream out(dir / name, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), std::streamsize(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + (dir / name).string());
  std::cout << (dir / name).string() << ": " << bytes.size() << " bytes\n";
}

std::string file_bytes(const fs::path& file) {
  const std::vector<char> b = detail::read_binary_file(file);
  return std::string(b.begin(), b.end());
}

// Both modes of a saved directory: checksums re-computed ('F') and the files as they are.
void write_bundle_seeds(const fs::path& out, const std::string& stem, const fs::path& saved) {
  write_seed(out, stem + "-fixed", fuzz::make_bundle(saved, 'F'));
  write_seed(out, stem + "-raw", fuzz::make_bundle(saved, 'R'));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: " << argv[0] << " <corpus root>\n";
    return 2;
  }
  const fs::path root = argv[1];
  const fs::path work = fuzz::fresh_directory("seeds");

  // npy: one array per dtype, and a 0-d and an empty one.
  const float f[6] = {1, 2, 3, 4, 5, 6};
  write_npy(work / "f32.npy", DType::float32, Shape{2, 3}, f, sizeof f);
  const double d = 0.25;
  write_npy(work / "f64.npy", DType::float64, Shape{}, &d, sizeof d);
  const std::uint8_t u[4] = {0, 1, 2, 255};
  write_npy(work / "u8.npy", DType::uint8, Shape{4}, u, sizeof u);
  const std::int64_t i64[2] = {-1, 1LL << 40};
  write_npy(work / "i64.npy", DType::int64, Shape{2, 1}, i64, sizeof i64);
  const std::int32_t i32[3] = {-7, 0, 7};
  write_npy(work / "i32.npy", DType::int32, Shape{3}, i32, sizeof i32);
  const std::uint8_t b[3] = {1, 0, 1};
  write_npy(work / "bool.npy", DType::boolean, Shape{3}, b, sizeof b);
  write_npy(work / "empty.npy", DType::float32, Shape{0, 5}, nullptr, 0);
  for (const char* name : {"f32", "f64", "u8", "i64", "i32", "bool", "empty"})
    write_seed(root / "fuzz_npy", name, file_bytes(work / (std::string(name) + ".npy")));

  // Checkpoint of the restore target (other values than the harness's target).
  fuzz::CheckpointTarget(2.0f).save(work / "checkpoint");
  write_bundle_seeds(root / "fuzz_checkpoint_restore", "target", work / "checkpoint");

  // Archives: with a camera, and without.
  const std::vector<Archive> archives = fuzz::fixture_archives();
  save_archive(archives[1], work / "archive");
  write_bundle_seeds(root / "fuzz_archive", "camera", work / "archive");
  {
    ReplayBuffer plain(ObservationSpec{2, {}}, 1, 2);
    for (int i = 0; i < 2; ++i)
      plain.add(Observation{Vector::Constant(2, float(i)), {}}, Vector::Constant(1, 0.5f), 1.0, Observation{Vector::Constant(2, 1.0f), {}},
                i == 1, false, false);
    save_archive(make_archive("plain", {{&plain, 2}}, ArchiveConfig{}, 1), work / "archive-plain");
    write_bundle_seeds(root / "fuzz_archive", "plain", work / "archive-plain");
  }

  // Teacher cache of the harness's archives and teacher.
  {
    ActorCritic<float> model(fuzz::fixture_spec(), fuzz::kFixtureActionDim, fuzz::fixture_model_config(), 3);
    TeacherCache<float> cache;
    cache.build(model.encoder, model.policy, model.store, archives, fuzz::kFixtureTeacherHash);
    cache.save(work / "teacher_cache");
    write_bundle_seeds(root / "fuzz_teacher_cache", "cache", work / "teacher_cache");
  }

  // Configs: every field, a partial override, the sections, router tables.
  ContinualConfig c;
  write_seed(root / "fuzz_config", "continual-full", to_json(c).dump(2));
  write_seed(root / "fuzz_config", "continual-partial",
             R"({"rlpd": {"gamma": 0.95, "model": {"actor": {"hidden": [64, 64]}}, "routing": "both"},)"
             R"( "trainer": {"max_env_steps": 2000, "checkpoint_dir": "ckpt"}, "archive": {"capacity": 0}, "scratch_stage": 1})");
  write_seed(root / "fuzz_config", "teacher-distillation", write_fields(TeacherDistillationConfig{}).dump(2));
  write_seed(root / "fuzz_config", "teacher-distillation-partial", R"({"distill_ratio": 0.5, "loss": "forward_kl", "sampling": "proportional"})");
  write_seed(root / "fuzz_config", "rlpd", to_json(c.rlpd).dump(2));
  write_seed(root / "fuzz_config", "trainer", to_json(c.trainer).dump(2));
  write_seed(root / "fuzz_config", "router", R"({"critic": ["encoder", "critic"], "actor": ["actor"], "distill": ["actor"]})");
  std::cout << "done\n";
  return 0;
}
