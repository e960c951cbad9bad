#include <doctest/doctest.h>

#include "cider/algo/actor_critic.hpp"
#include "cider/data/archive_store.hpp"
#include "cider/data/task_sampler.hpp"
#include "cider/algo/teacher_cache.hpp"
#include "test_util.hpp"

#include <fstream>
#include <set>

using namespace cider;

namespace {
ObservationSpec spec() { return ObservationSpec{3, {CameraSpec{"wrist", 1, 2, 2}}}; }

ReplayBuffer numbered_buffer(int n, float offset) {
  ReplayBuffer b(spec(), 2, n);
  for (int i = 0; i < n; ++i) {
    Observation o, next;
    o.state = Vector::Constant(3, offset + float(i));
    next.state = o.state.array() + 0.5f;
    o.images = {std::vector<std::uint8_t>(4, std::uint8_t(i % 256))};
    next.images = o.images;
    Vector a(2);
    a << 0.1f * float(i % 10), -0.5f;
    b.add(o, a, i % 7 == 0 ? 1.0 : 0.0, next, i % 7 == 0, i % 11 == 0, i % 2 == 0);
  }
  return b;
}
}  // namespace

TEST_CASE("make_archive: reservoir selection of at most capacity transitions from several sources, seeded") {
  const ReplayBuffer online = numbered_buffer(300, 0), demo = numbered_buffer(50, 1000);
  ArchiveConfig cfg;
  cfg.capacity = 100;
  const Archive a = make_archive("t", {{&online, 300}, {&demo, 20}}, cfg, 5);
  CHECK(a.transitions.size() == 100);
  CHECK(a.source_transitions == 320);
  int from_demo = 0;
  std::set<float> distinct;
  for (Eigen::Index i = 0; i < 100; ++i) {
    const float s = a.transitions.states()(0, i);
    from_demo += s >= 1000 ? 1 : 0;
    CHECK((s < 300 || (s >= 1000 && s < 1020)));  // only the first 20 demo transitions were eligible
    distinct.insert(s);
  }
  CHECK(distinct.size() == 100);  // a subset: no transition twice
  CHECK(from_demo > 0);
  CHECK(from_demo < 20);
  const Archive again = make_archive("t", {{&online, 300}, {&demo, 20}}, cfg, 5);
  CHECK(again.transitions.states() == a.transitions.states());
  cfg.capacity = 0;
  CHECK(make_archive("t", {{&online, 300}}, cfg, 1).transitions.size() == 300);  // unbounded keeps all
  cfg.capacity_bytes = 10 * bytes_per_transition(spec(), 2);
  CHECK(make_archive("t", {{&online, 300}}, cfg, 1).transitions.size() == 10);
  CHECK_THROWS_AS(make_archive("t", {{&online, 301}}, cfg, 1), std::invalid_argument);
}

TEST_CASE("make_archive: a source kept whole leads the archive in order; the reservoir fills what capacity it leaves") {
  const ReplayBuffer online = numbered_buffer(300, 0), episodes = numbered_buffer(30, 5000);
  ArchiveConfig cfg;
  cfg.capacity = 100;
  const Archive a = make_archive("t", {{&online, 300}, {&episodes, 30, true}}, cfg, 5);
  REQUIRE(a.transitions.size() == 100);
  CHECK(a.source_transitions == 330);
  for (Eigen::Index i = 0; i < 30; ++i) CHECK(a.transitions.states()(0, i) == 5000 + float(i));
  std::set<float> rest;
  for (Eigen::Index i = 30; i < 100; ++i) rest.insert(a.transitions.states()(0, i));
  CHECK(rest.size() == 70);
  CHECK(*rest.rbegin() < 300);  // the other 70 come from the online buffer
  CHECK(a.kept_whole == 30);
  test::TempDir dir("cider_archive_whole");
  save_archive(a, dir.path / "a");
  CHECK(load_archive(dir.path / "a").kept_whole == 30);
  cfg.capacity = 20;
  CHECK_THROWS_WITH_AS(make_archive("t", {{&online, 300}, {&episodes, 30, true}}, cfg, 5), doctest::Contains("30 transitions to keep whole"),
                       std::invalid_argument);
}

TEST_CASE("archives persist atomically as numpy-readable directories and load back exactly") {
  test::TempDir dir("cider_archive");
  const ReplayBuffer online = numbered_buffer(40, 0);
  ArchiveConfig cfg;
  cfg.capacity = 25;
  ArchiveStore store(dir.path / "archives");
  store.add(make_archive("socket insertion", {{&online, 40}}, cfg, 2));
  store.add(make_archive("hook", {{&online, 40}}, cfg, 3));
  CHECK(std::filesystem::exists(dir.path / "archives" / "00-socket_insertion" / "manifest.json"));
  CHECK(std::filesystem::exists(dir.path / "archives" / "01-hook" / "state.npy"));
  const std::string script = R"(
import json, sys, numpy as np, os
d = sys.argv[1]
m = json.load(open(os.path.join(d, 'manifest.json')))
assert m['meta']['kind'] == 'cider.archive' and m['meta']['task'] == 'socket insertion', m['meta']
s = np.load(os.path.join(d, 'state.npy')); img = np.load(os.path.join(d, 'image0.npy'))
a = np.load(os.path.join(d, 'action.npy')); t = np.load(os.path.join(d, 'terminated.npy'))
assert s.shape == (25, 3) and s.dtype == np.float32, s.shape
assert img.shape == (25, 4) and img.dtype == np.uint8
assert a.shape == (25, 2) and t.dtype == np.bool_
assert np.all(s[:, 0] == s[:, 1]) and np.all(img[:, 0] == (s[:, 0].astype(int) % 256))
print(int(s[:, 0].sum()))
)";
  const std::filesystem::path out = dir.path / "sum.txt";
  REQUIRE_MESSAGE(test::run_python(dir, script, dir.path / "archives" / "00-socket_insertion", out) == 0, test::kNeedsNumpy);
  long long numpy_sum = 0;
  std::ifstream(out) >> numpy_sum;
  CHECK(numpy_sum == (long long)store[0].transitions.states().row(0).leftCols(25).sum());

  ArchiveStore reloaded(dir.path / "archives");
  reloaded.load();
  REQUIRE(reloaded.size() == 2);
  CHECK(reloaded[0].task == "socket insertion");
  CHECK(reloaded[1].task == "hook");
  CHECK(reloaded[1].transitions.states() == store[1].transitions.states());
  CHECK(reloaded[1].transitions.images()[0] == store[1].transitions.images()[0]);
  CHECK(reloaded[1].transitions.terminated() == store[1].transitions.terminated());
  CHECK(reloaded[1].source_transitions == 40);
  // No temporary directories are left behind.
  for (const auto& e : std::filesystem::directory_iterator(dir.path / "archives")) CHECK(e.path().filename().string().front() != '.');
}

TEST_CASE("loading a damaged archive fails with an error naming the file or field") {
  test::TempDir dir("cider_archive_bad");
  const ReplayBuffer online = numbered_buffer(10, 0);
  save_archive(make_archive("t", {{&online, 10}}, ArchiveConfig{}, 1), dir.path / "a");
  test::edit_bytes(dir.path / "a" / "action.npy", [](std::vector<char>& b) { b.back() ^= 0x5a; });
  CHECK(test::contains(test::error_of<std::exception>([&] { load_archive(dir.path / "a"); }), "action"));
  save_archive(make_archive("t", {{&online, 10}}, ArchiveConfig{}, 1), dir.path / "b");
  std::filesystem::remove(dir.path / "b" / "reward.npy");
  CHECK(test::contains(test::error_of<std::exception>([&] { load_archive(dir.path / "b"); }), "reward"));
  CheckpointWriter w(dir.path / "c");
  w.add_scalar("x", 1.0);
  w.commit();
  CHECK(test::contains(test::error_of<std::exception>([&] { load_archive(dir.path / "c"); }), "kind"));
}

TEST_CASE("task-balanced sampling gives each task an equal share whatever its size; proportional follows sizes") {
  TaskSampler balanced({10, 1000, 100000}, TaskSampling::Balanced, 1);
  TaskSampler proportional({10, 1000, 100000}, TaskSampling::Proportional, 1);
  std::vector<int> b(3), p(3);
  for (int i = 0; i < 30000; ++i) {
    const auto d = balanced.draw();
    ++b[std::size_t(d.task)];
    CHECK(d.index < std::vector<long long>{10, 1000, 100000}[std::size_t(d.task)]);
    ++p[std::size_t(proportional.draw().task)];
  }
  for (int n : b) CHECK(std::abs(n - 10000) < 400);
  CHECK(p[0] < 20);
  CHECK(p[2] > 29000);
  TaskSampler again({10, 1000, 100000}, TaskSampling::Balanced, 1);
  TaskSampler copy({10, 1000, 100000}, TaskSampling::Balanced, 1);
  for (int i = 0; i < 100; ++i) CHECK(again.draw().index == copy.draw().index);
  CHECK_THROWS_AS(TaskSampler({}, TaskSampling::Balanced, 1), std::invalid_argument);
  CHECK_THROWS_AS(TaskSampler({3, 0}, TaskSampling::Balanced, 1), std::invalid_argument);
}

TEST_CASE("teacher cache: the teacher's outputs on every archived state, persisted, rebuilt when the teacher changes") {
  test::TempDir dir("cider_cache");
  ActorCritic<float> model(spec(), 2, ActorCriticConfig{}, 3);
  const ReplayBuffer a = numbered_buffer(30, 0), b = numbered_buffer(7, 50);
  const std::vector<Archive> archives{make_archive("a", {{&a, 30}}, ArchiveConfig{}, 1), make_archive("b", {{&b, 7}}, ArchiveConfig{}, 1)};
  const std::uint64_t hash = parameter_hash(model.store, {groups::encoder, groups::actor});
  TeacherCache<float> cache;
  cache.build(model.encoder, model.policy, model.store, archives, hash, 8);  // chunks of 8: exercises the tail
  REQUIRE(cache.tasks().size() == 2);
  CHECK(cache.tasks()[1].mean.cols() == 7);
  // Entry j equals a direct batch-1 forward of archived state j.
  Tape<float> t;
  Matrix<float> s(3, 1), img(4, 1);
  std::vector<Matrix<float>> imgs{img};
  archives[0].transitions.copy_observation_into(s, imgs, 0, 13);
  const GaussianParams<float> p = model.policy.forward(t, model.store, model.encoder.forward(t, model.store, t.constant(s), {t.constant(imgs[0])}));
  CHECK((p.mean.value().col(0) - cache.tasks()[0].mean.col(13)).cwiseAbs().maxCoeff() < 1e-5f);
  CHECK((p.log_std.value().col(0) - cache.tasks()[0].log_std.col(13)).cwiseAbs().maxCoeff() < 1e-5f);

  cache.save(dir.path / "cache");
  TeacherCache<float> loaded;
  CHECK(loaded.load(dir.path / "cache", hash, archives));
  CHECK(loaded.tasks()[0].mean == cache.tasks()[0].mean);
  model.store.values(model.store.require_group(groups::actor))(0) += 0.1f;  // another teacher
  const std::uint64_t other = parameter_hash(model.store, {groups::encoder, groups::actor});
  CHECK(other != hash);
  TeacherCache<float> stale;
  CHECK_FALSE(stale.load(dir.path / "cache", other, archives));
  CHECK_FALSE(stale.load(dir.path / "cache", hash, {archives[0]}));
  CHECK_FALSE(stale.load(dir.path / "missing", hash, archives));
}

TEST_CASE("teacher cache drift: zero for the teacher itself, the closed-form reverse KL after the policy moves") {
  ActorCritic<float> model(spec(), 2, ActorCriticConfig{}, 3);
  const ReplayBuffer a = numbered_buffer(30, 0), b = numbered_buffer(7, 50);
  const std::vector<Archive> archives{make_archive("a", {{&a, 30}}, ArchiveConfig{}, 1), make_archive("b", {{&b, 7}}, ArchiveConfig{}, 1)};
  TeacherCache<float> cache;
  cache.build(model.encoder, model.policy, model.store, archives, 1, 8);
  std::vector<double> kl = cache.drift(model.encoder, model.policy, model.store, archives, 8);
  REQUIRE(kl.size() == 2);
  CHECK(std::abs(kl[0]) < 1e-6);
  CHECK(std::abs(kl[1]) < 1e-6);

  model.store.values(model.store.require_group(groups::actor)).array() += 0.05f;  // the student moves
  kl = cache.drift(model.encoder, model.policy, model.store, archives, 8);
  // Reference: KL(student || teacher) summed over action dims, averaged over archive b's states.
  double expected = 0;
  for (Eigen::Index j = 0; j < 7; ++j) {
    Tape<float> t;
    Matrix<float> s(3, 1), img(4, 1);
    std::vector<Matrix<float>> imgs{img};
    archives[1].transitions.copy_observation_into(s, imgs, 0, j);
    const GaussianParams<float> p = model.policy.forward(t, model.store, model.encoder.forward(t, model.store, t.constant(s), {t.constant(imgs[0])}));
    for (Eigen::Index d = 0; d < 2; ++d) {
      const double mu_p = p.mean.value()(d, 0), ls_p = p.log_std.value()(d, 0);
      const double mu_q = cache.tasks()[1].mean(d, j), ls_q = cache.tasks()[1].log_std(d, j);
      expected += ls_q - ls_p + (std::exp(2 * ls_p) + (mu_p - mu_q) * (mu_p - mu_q)) / (2 * std::exp(2 * ls_q)) - 0.5;
    }
  }
  expected /= 7;
  CHECK(expected > 1e-4);
  CHECK(kl[1] == doctest::Approx(expected).epsilon(1e-3));
  CHECK(kl[0] > 1e-4);
  CHECK_THROWS_AS(cache.drift(model.encoder, model.policy, model.store, {archives[0]}), std::invalid_argument);
}
