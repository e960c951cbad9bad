// Hardening: an archive's or a teacher cache's metadata is compared with the files (and with
// limits) before it sizes an allocation or a copy.
#include <doctest/doctest.h>

#include "cider/algo/actor_critic.hpp"
#include "cider/data/archive_store.hpp"
#include "cider/algo/teacher_cache.hpp"
#include "test_util.hpp"

#include <fstream>
#include <limits>

namespace fs = std::filesystem;
using namespace cider;
using test::contains;

namespace {

ObservationSpec spec() { return ObservationSpec{3, {CameraSpec{"wrist", 1, 2, 2}}}; }

ReplayBuffer numbered_buffer(int n, float offset) {
  ReplayBuffer b(spec(), 2, n);
  for (int i = 0; i < n; ++i) {
    Observation o{Vector::Constant(3, offset + float(i)), {std::vector<std::uint8_t>(4, std::uint8_t(i))}};
    b.add(o, Vector::Constant(2, 0.25f), double(i), o, false, false, i % 2 == 0);
  }
  return b;
}

// A saved archive of 10 transitions in dir/name.
fs::path saved_archive(const test::TempDir& dir, const std::string& name = "a") {
  const ReplayBuffer online = numbered_buffer(10, 0);
  save_archive(make_archive("t", {{&online, 10}}, ArchiveConfig{}, 1), dir / name);
  return dir / name;
}

void edit_meta(const fs::path& dir, const std::function<void(json&)>& edit) {
  json m = read_json_file(dir / "manifest.json");
  edit(m.at("meta"));
  std::ofstream(dir / "manifest.json") << m.dump(2);
}

// The std::runtime_error of loading the archive at `dir` after `edit` of its manifest's meta.
std::string load_error_after(const fs::path& dir, const std::function<void(json&)>& edit) {
  edit_meta(dir, edit);
  return test::error_of<std::runtime_error>([&] { load_archive(dir); });
}

}  // namespace

TEST_CASE("archive metadata: counts and sizes are compared with the files before anything is allocated") {
  test::TempDir dir("cider_meta");
  // 2^40 transitions would be a 24 TB request before the fix.
  std::string e = load_error_after(saved_archive(dir), [](json& m) { m["count"] = std::int64_t(1) << 40; });
  CHECK(contains(e, "manifest.json"));
  CHECK(contains(e, "count"));
  CHECK(contains(e, "10 transitions"));
  e = load_error_after(saved_archive(dir), [](json& m) { m["observation_spec"]["state_dim"] = 1 << 30; });
  CHECK(contains(e, "observation_spec.state_dim"));
  e = load_error_after(saved_archive(dir), [](json& m) { m["observation_spec"]["state_dim"] = 1000; });
  CHECK(contains(e, "tensor 'state'"));
  e = load_error_after(saved_archive(dir), [](json& m) { m["action_dim"] = 1 << 30; });
  CHECK(contains(e, "action_dim"));
  e = load_error_after(saved_archive(dir), [](json& m) { m["count"] = 10.5; });
  CHECK(contains(e, "count"));
  // Untouched, the archive loads.
  CHECK(load_archive(saved_archive(dir, "intact")).transitions.size() == 10);
}

TEST_CASE("archive metadata: negative, huge or missing camera sizes are refused naming the field") {
  test::TempDir dir("cider_meta");
  const auto camera_error = [&](const char* field, const json& value) {
    return load_error_after(saved_archive(dir), [&](json& m) { m["observation_spec"]["cameras"][0][field] = value; });
  };
  CHECK(contains(camera_error("channels", -1), "observation_spec.cameras[0].channels"));
  CHECK(contains(camera_error("height", 0), "observation_spec.cameras[0].height"));
  CHECK(contains(camera_error("width", 100000), "observation_spec.cameras[0].width"));
  CHECK(contains(camera_error("height", 1.5), "height"));
  // Each side within its limit, the product beyond int: the signed overflow in pixels() before the fix.
  std::string e = load_error_after(saved_archive(dir), [](json& m) {
    m["observation_spec"]["cameras"][0] = {{"name", "wrist"}, {"channels", 256}, {"height", 8192}, {"width", 8192}};
  });
  CHECK(contains(e, "cameras[0]: channels x height x width"));
  // A camera-less spec must not drop the archive's images.
  e = load_error_after(saved_archive(dir), [](json& m) { m["observation_spec"]["cameras"] = nullptr; });
  CHECK(contains(e, "cameras"));
  e = load_error_after(saved_archive(dir), [](json& m) { m["observation_spec"]["cameras"] = json::array(); });
  CHECK(contains(e, "extra tensor 'image0'"));
  // The live buffer refuses the same specs.
  CHECK_THROWS_AS(ReplayBuffer(ObservationSpec{3, {CameraSpec{"c", -1, 2, 2}}}, 2, 4), std::invalid_argument);
  CHECK_THROWS_AS(ReplayBuffer(ObservationSpec{3, {CameraSpec{"c", 256, 8192, 8192}}}, 2, 4), std::invalid_argument);
}

namespace {

struct CacheFixture {
  CacheFixture() : model(spec(), 2, ActorCriticConfig{}, 3) {
    const ReplayBuffer a = numbered_buffer(30, 0), b = numbered_buffer(7, 50);
    archives = {make_archive("a", {{&a, 30}}, ArchiveConfig{}, 1), make_archive("b", {{&b, 7}}, ArchiveConfig{}, 1)};
    hash = parameter_hash(model.store, {groups::encoder, groups::actor});
    cache.build(model.encoder, model.policy, model.store, archives, hash);
    cache.save(dir / "cache");
  }
  // Rewrites the saved cache with tensor `name` replaced by a rows x cols matrix of `fill` (meta kept).
  void replace_tensor(const std::string& name, Eigen::Index rows, Eigen::Index cols, float fill = 0) {
    const CheckpointReader r(dir / "cache");
    CheckpointWriter w(dir / "cache");
    for (const std::string& n : r.names())
      if (n == name) w.add_matrix(n, Matrix<float>::Constant(rows, cols, fill));
      else w.add_matrix(n, r.matrix<float>(n));
    w.meta() = r.meta();
    w.commit();
  }
  test::TempDir dir{"cider_meta_cache"};
  ActorCritic<float> model;
  std::vector<Archive> archives;
  std::uint64_t hash = 0;
  TeacherCache<float> cache;
};

}  // namespace

TEST_CASE("teacher cache metadata: the right hash with the wrong shapes is refused, not loaded") {
  for (const auto& [rows, cols] : {std::pair<Eigen::Index, Eigen::Index>{2, 3}, {5, 30}, {2, 31}}) {
    CAPTURE(rows);
    CAPTURE(cols);
    CacheFixture f;
    f.replace_tensor("task0/log_std", rows, cols);
    TeacherCache<float> loaded;
    const std::string e = test::error_of<CheckpointError>([&] { loaded.load(f.dir / "cache", f.hash, f.archives); });
    CHECK(contains(e, "tensor 'task0/log_std'"));
    CHECK(loaded.tasks().empty());
  }
  CacheFixture f;
  edit_meta(f.dir / "cache", [](json& m) { m["sizes"] = {30.5, 7}; });  // truncated to 30 before the fix
  TeacherCache<float> loaded;
  CHECK(contains(test::error_of<std::runtime_error>([&] { loaded.load(f.dir / "cache", f.hash, f.archives); }), "field 'sizes'[0]: expected an integer"));
  // drift() refuses a policy of another action size instead of reading past the cached means.
  ActorCritic<float> wider(spec(), 3, ActorCriticConfig{}, 3);
  CHECK_THROWS_AS(f.cache.drift(wider.encoder, wider.policy, wider.store, f.archives), std::invalid_argument);
  // Intact, it loads.
  CacheFixture intact;
  CHECK(loaded.load(intact.dir / "cache", intact.hash, intact.archives));
  CHECK(loaded.tasks()[1].mean == intact.cache.tasks()[1].mean);
}

TEST_CASE("teacher cache values: NaN or infinite teacher outputs with valid checksums are refused, not loaded") {
  for (const auto& [tensor, value] : {std::pair<const char*, float>{"task1/mean", std::numeric_limits<float>::quiet_NaN()},
                                      {"task0/log_std", std::numeric_limits<float>::infinity()}}) {
    CAPTURE(tensor);
    CacheFixture f;
    f.replace_tensor(tensor, 2, std::string(tensor) == "task1/mean" ? 7 : 30, value);
    TeacherCache<float> loaded;
    const std::string e = test::error_of<CheckpointError>([&] { loaded.load(f.dir / "cache", f.hash, f.archives); });
    CHECK(contains(e, std::string("tensor '") + tensor + "' contains NaN or Inf"));
    CHECK(contains(e, "teacher cache"));
    CHECK(loaded.tasks().empty());
  }
}
