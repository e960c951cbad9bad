// Hardening: a restore checks every value against the invariants the live objects enforce, and
// stays all-or-nothing when a value is refused.
#include <doctest/doctest.h>

#include "cider/data/model_checkpoint.hpp"
#include "cider/data/replay_buffer.hpp"
#include "test_util.hpp"

#include <cmath>
#include <cstring>
#include <limits>

namespace fs = std::filesystem;
using namespace cider;
using test::contains;
using test::error_of;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

// Rewrites the checkpoint `dir` (valid checksums) with element `index` of tensor `name` set to `value`.
template <class T>
void set_element(const fs::path& dir, const std::string& name, std::size_t index, T value) {
  const CheckpointReader r(dir);
  CheckpointWriter w(dir);
  for (const std::string& n : r.names()) {
    const NpyArray& a = r.tensor(n);
    std::vector<char> bytes(a.data(), a.data() + a.nbytes());
    if (n == name) {
      REQUIRE(a.dtype() == dtype_of<T>());
      REQUIRE((index + 1) * sizeof(T) <= bytes.size());
      std::memcpy(bytes.data() + index * sizeof(T), &value, sizeof(T));
    }
    w.add(n, a.dtype(), a.shape(), bytes.data(), bytes.size());
  }
  w.meta() = r.meta();
  w.commit();
}

const ObservationSpec kSpec{3, {}};

ReplayBuffer filled_buffer(int n) {
  ReplayBuffer b(kSpec, 2, 8);
  for (int i = 0; i < n; ++i) {
    Observation o{Vector::Constant(3, float(i)), {}}, next{Vector::Constant(3, float(i + 1)), {}};
    b.add(o, Vector::Constant(2, 0.5f), double(i), next, i == n - 1, false, i % 2 == 0);
  }
  return b;
}

fs::path save_buffer(const test::TempDir& dir, const ReplayBuffer& b) {
  CheckpointWriter w(dir / "ckpt");
  b.save(w, "replay");
  w.commit();
  return dir / "ckpt";
}

// The CheckpointError of restoring `dir` into a buffer holding 2 transitions, which must stay as it was.
std::string restore_error(const fs::path& dir) {
  ReplayBuffer target = filled_buffer(2);
  const CheckpointReader r(dir);
  CheckpointRestore restore(r);
  const std::string e = error_of<CheckpointError>([&] {
    target.stage_restore(r, restore, "replay");
    restore.commit();
  });
  CHECK(target.size() == 2);
  CHECK(target.total_added() == 2);
  CHECK(target.rewards()(1) == 1.0f);
  return e;
}

}  // namespace

TEST_CASE("replay restore: NaN or infinite states, actions and rewards are refused like add() refuses them") {
  struct Case {
    const char* tensor;
    std::size_t index;
    float value;
    const char* message;
  };
  const float nan = float(kNaN), inf = float(kInf);
  for (const Case& c : {Case{"replay/state", 4, nan, "transition 1: observation state"},
                        Case{"replay/next_state", 0, -inf, "transition 0: next observation state"},
                        Case{"replay/action", 9, nan, "transition 4: action"},
                        Case{"replay/reward", 3, nan, "transition 3: reward"},
                        Case{"replay/reward", 0, inf, "transition 0: reward"}}) {
    CAPTURE(c.tensor);
    test::TempDir dir("cider_restore");
    const fs::path ckpt = save_buffer(dir, filled_buffer(5));
    set_element(ckpt, c.tensor, c.index, c.value);
    const std::string e = restore_error(ckpt);
    CHECK(contains(e, "replay buffer 'replay'"));
    CHECK(contains(e, c.message));
    CHECK(contains(e, "NaN or Inf"));
  }
  // The same values are refused by add().
  ReplayBuffer live(kSpec, 2, 8);
  const Observation ok{Vector::Zero(3), {}};
  CHECK_THROWS_AS(live.add(ok, Vector::Zero(2), kNaN, ok, false, false, false), std::invalid_argument);
  CHECK_THROWS_AS(live.add(Observation{Vector::Constant(3, float(kInf)), {}}, Vector::Zero(2), 0, ok, false, false, false),
                  std::invalid_argument);
}

TEST_CASE("replay restore: counters that no live buffer can have are refused") {
  for (const std::int64_t added : {std::int64_t(-1), std::int64_t(3), std::int64_t(9)}) {
    CAPTURE(added);
    test::TempDir dir("cider_restore");
    const fs::path ckpt = save_buffer(dir, filled_buffer(5));
    set_element(ckpt, "replay/added", 0, added);
    CHECK(contains(restore_error(ckpt), "added " + std::to_string(added)));
  }
  test::TempDir dir("cider_restore");
  const fs::path ckpt = save_buffer(dir, filled_buffer(5));
  set_element(ckpt, "replay/size", 0, std::int64_t(-4));
  CHECK(contains(restore_error(ckpt), "size -4"));
  // An intact checkpoint still restores.
  ReplayBuffer target(kSpec, 2, 8);
  const CheckpointReader r(save_buffer(dir, filled_buffer(5)));
  CheckpointRestore restore(r);
  target.stage_restore(r, restore, "replay");
  restore.commit();
  CHECK(target.size() == 5);
  CHECK(target.rewards()(4) == 4.0f);
}

namespace {

struct Model {
  Model() {
    store.add("actor", "W", 3, 2);
    adam = std::make_unique<Adam<float>>(store, store.mask_of({"actor"}));
    store.grads(0).setOnes();
    adam->step(store);
  }
  ParamStore<float> store;
  std::unique_ptr<Adam<float>> adam;
};

// The CheckpointError of loading `dir` into a fresh Model, whose parameters and Adam must stay as they were.
std::string load_error(const fs::path& dir) {
  Model m;
  const VectorX<float> values = m.store.values(0), v = m.adam->state()[0].v;
  const std::string e = error_of<CheckpointError>([&] { load_checkpoint(dir, m.store, {{"actor", m.adam.get()}}); });
  CHECK(m.store.values(0) == values);
  CHECK(m.adam->state()[0].v == v);
  CHECK(m.adam->steps() == 1);
  CHECK(m.adam->config().lr == 3e-4);
  return e;
}

fs::path save_model(const test::TempDir& dir) {
  Model m;
  m.store.values(0).setConstant(0.25f);
  save_checkpoint(dir / "ckpt", m.store, {{"actor", m.adam.get()}});
  return dir / "ckpt";
}

}  // namespace

TEST_CASE("Adam restore: a learning rate, step count or moment the live optimiser refuses is refused") {
  for (const double lr : {kNaN, -1e-3, 0.0, kInf}) {
    CAPTURE(lr);
    test::TempDir dir("cider_restore");
    const fs::path ckpt = save_model(dir);
    set_element(ckpt, "optim/actor/lr", 0, lr);
    const std::string e = load_error(ckpt);
    CHECK(contains(e, "optimiser 'actor'"));
    CHECK(contains(e, "lr"));
    // The constructor refuses the same value.
    AdamConfig c;
    c.lr = lr;
    CHECK_THROWS_AS(Adam<float>(ParamStore<float>{}, GroupMask{}, c), std::invalid_argument);
  }
  test::TempDir dir("cider_restore");
  fs::path ckpt = save_model(dir);
  set_element(ckpt, "optim/actor/steps", 0, std::int64_t(-3));
  CHECK(contains(load_error(ckpt), "steps"));
  ckpt = save_model(dir);
  set_element(ckpt, "optim/actor/actor/v", 2, -1.0f);
  CHECK(contains(load_error(ckpt), "second moment"));
  ckpt = save_model(dir);
  set_element(ckpt, "optim/actor/actor/v", 0, float(kInf));
  CHECK(contains(load_error(ckpt), "second moment"));
  ckpt = save_model(dir);
  set_element(ckpt, "optim/actor/actor/m", 5, float(kNaN));
  CHECK(contains(load_error(ckpt), "first moment"));
  // set_lr and set_steps keep the same invariants.
  Model m;
  CHECK_THROWS_AS(m.adam->set_lr(kNaN), std::invalid_argument);
  CHECK_THROWS_AS(m.adam->set_steps(-1), std::invalid_argument);
  CHECK(m.adam->config().lr == 3e-4);
  // An intact checkpoint still loads.
  ckpt = save_model(dir);
  Model loaded;
  load_checkpoint(ckpt, loaded.store, {{"actor", loaded.adam.get()}});
  CHECK(loaded.store.values(0)(0) == 0.25f);
}
