#include <doctest/doctest.h>

#include "cider/data/model_checkpoint.hpp"
#include "test_util.hpp"

#include <sys/resource.h>

#include <csignal>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <set>

namespace fs = std::filesystem;
using namespace cider;
using namespace cider::test;

namespace {

void edit_manifest(const fs::path& dir, const std::function<void(json&)>& edit) {
  json m = read_json_file(dir / "manifest.json");
  edit(m);
  std::ofstream(dir / "manifest.json") << m.dump(2);
}

std::string file_of(const fs::path& dir, const std::string& tensor) {
  const json manifest = read_json_file(dir / "manifest.json");
  for (const json& t : manifest.at("tensors"))
    if (t.at("name") == tensor) return t.at("file").get<std::string>();
  FAIL("no tensor " << tensor);
  return {};
}

// A small actor-critic-like model: groups encoder, actor, critic (and optionally temperature),
// a critic Adam over encoder + critic and an actor Adam over actor.
template <class T>
struct Model {
  explicit Model(Eigen::Index critic_in = 12, bool temperature = false, double critic_beta1 = 0.9) {
    store.add("encoder", "W", 8, 5);
    store.add("encoder", "b", 8, 1);
    store.add("actor", "W", 4, 8);
    store.add("actor", "b", 4, 1);
    store.add("critic", "W", 1, critic_in);
    store.add("critic", "b", 1, 1);
    if (temperature) store.add("temperature", "rho", 1, 1);
    AdamConfig critic_config;
    critic_config.beta1 = critic_beta1;
    critic_opt = std::make_unique<Adam<T>>(store, store.mask_of({"encoder", "critic"}), critic_config);
    actor_opt = std::make_unique<Adam<T>>(store, store.mask_of({"actor"}));
  }
  void randomise(unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int g = 0; g < store.num_groups(); ++g)
      for (auto& x : store.values(g)) x = T(u(rng));
  }
  void train(int steps, unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n;
    for (int s = 0; s < steps; ++s) {
      for (int g = 0; g < store.num_groups(); ++g)
        for (auto& x : store.grads(g)) x = T(n(rng));
      critic_opt->step(store);
      actor_opt->step(store);
    }
  }
  NamedAdams<T> adams() { return {{"critic", critic_opt.get()}, {"actor", actor_opt.get()}}; }
  NamedConstAdams<T> const_adams() const { return {{"critic", critic_opt.get()}, {"actor", actor_opt.get()}}; }

  // Every value, Adam moment, step count and learning rate, as bytes (for bit-exact comparison).
  std::vector<char> snapshot() const {
    std::vector<char> out;
    const auto append = [&](const void* p, std::size_t n) {
      out.insert(out.end(), static_cast<const char*>(p), static_cast<const char*>(p) + n);
    };
    for (int g = 0; g < store.num_groups(); ++g) append(store.values(g).data(), store.values(g).size() * sizeof(T));
    for (const Adam<T>* opt : {critic_opt.get(), actor_opt.get()}) {
      for (const auto& s : opt->state()) {
        append(s.m.data(), s.m.size() * sizeof(T));
        append(s.v.data(), s.v.size() * sizeof(T));
      }
      const long long steps = opt->steps();
      const double lr = opt->config().lr;
      append(&steps, sizeof steps);
      append(&lr, sizeof lr);
    }
    return out;
  }

  ParamStore<T> store;
  std::unique_ptr<Adam<T>> critic_opt, actor_opt;
};

// A trained float model saved to dir/"ckpt" with meta {"step": 3}.
fs::path save_trained(const TempDir& dir, const Model<float>& model) {
  const fs::path ckpt = dir / "ckpt";
  save_checkpoint(ckpt, model.store, model.const_adams(), json{{"step", 3}});
  return ckpt;
}

Model<float> trained_model(Eigen::Index critic_in = 12, bool temperature = false) {
  Model<float> m(critic_in, temperature);
  m.randomise(1);
  m.train(3, 2);
  return m;
}

}  // namespace

TEST_CASE("checkpoint writer and reader round trip every dtype, 0-d and empty tensors, and meta") {
  TempDir dir("checkpoint-");
  const float f4[] = {1.5f, -2.f, 3.25f, 0.f, -0.f, 1e-30f};
  const std::uint8_t u1[] = {0, 7, 255, 128, 1};
  const std::int32_t i4[] = {-1, 2, 3, 4};
  const bool b1[] = {true, false, true};
  const std::vector<double> borrowed = {9, 8, 7};
  Eigen::MatrixXd matrix(3, 2);
  matrix << 1, 2, 3, 4, 5, 6;

  CheckpointWriter w(dir / "ckpt");
  w.add("a/f4", {2, 3}, f4)
      .add_scalar("a/f8", 2.5)
      .add("a/u1", {5}, u1)
      .add("b/i4", {2, 2}, i4)
      .add_scalar("b/i8", -(std::int64_t(1) << 40))
      .add("b/b1", {3}, b1)
      .add("empty", {0, 4}, f4)
      .add_matrix("matrix", matrix)
      .add_borrowed("borrowed", DType::float64, {3}, borrowed.data(), 3 * sizeof(double));
  w.meta() = {{"run", "x"}, {"counters", {{"env_steps", 1234}}}, {"list", {1, 2}}};
  CHECK(error_of<CheckpointError>([&] { w.add_scalar("a/f8", 1.0); }) == "checkpoint '" + (dir / "ckpt").string() + "': tensor 'a/f8' added twice");
  w.commit();

  const CheckpointReader r(dir / "ckpt");
  CHECK(r.library_version() == CIDER_VERSION_STRING);
  CHECK(r.manifest().at("schema_version") == kCheckpointSchemaVersion);
  CHECK(r.meta() == json{{"run", "x"}, {"counters", {{"env_steps", 1234}}}, {"list", {1, 2}}});
  CHECK(r.names() == std::vector<std::string>{"a/f4", "a/f8", "a/u1", "b/i4", "b/i8", "b/b1", "empty", "matrix", "borrowed"});
  CHECK(r.names_under("a") == std::vector<std::string>{"a/f4", "a/f8", "a/u1"});
  CHECK(r.tensor("a/f4").to_vector<float>() == std::vector<float>(f4, f4 + 6));
  CHECK(std::memcmp(r.tensor("a/f4").data(), f4, sizeof f4) == 0);
  CHECK(r.scalar<double>("a/f8") == 2.5);
  CHECK(r.tensor("a/u1").to_vector<std::uint8_t>() == std::vector<std::uint8_t>(u1, u1 + 5));
  CHECK(r.tensor("b/i4").shape() == Shape{2, 2});
  CHECK(r.scalar<std::int64_t>("b/i8") == -(std::int64_t(1) << 40));
  CHECK(r.tensor("b/b1").to_vector<bool>() == std::vector<bool>{true, false, true});
  CHECK(r.tensor("empty").shape() == Shape{0, 4});
  CHECK(r.tensor("matrix").shape() == Shape{2, 3});
  CHECK(r.matrix<double>("matrix") == matrix);
  CHECK(r.tensor("borrowed").to_vector<double>() == borrowed);
  CHECK(contains(error_of<CheckpointError>([&] { r.tensor("nope"); }), "has no tensor 'nope'"));
  CHECK(contains(error_of<CheckpointError>([&] { r.scalar<float>("a/f8"); }), "tensor 'a/f8': the caller expects () float32, the checkpoint has () float64"));
}

TEST_CASE("checkpoint files are plain .npy and the manifest checksums can be recomputed in Python") {
  TempDir dir("checkpoint-");
  const Model<float> model = trained_model();
  const fs::path ckpt = save_trained(dir, model);
  const fs::path out = dir / "python.out";
  const int rc = run_python(dir, R"(
import json, sys
import numpy as np
d = sys.argv[1]
m = json.load(open(f'{d}/manifest.json'))
assert m['format'] == 'cider-checkpoint' and m['schema_version'] == 1, m
assert m['meta'] == {'step': 3}, m['meta']
def fnv1a64(data):
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xffffffffffffffff
    return 'fnv1a64:%016x' % h
for t in m['tensors']:
    raw = open(f"{d}/{t['file']}", 'rb').read()
    assert len(raw) == t['bytes'], t
    assert fnv1a64(raw) == t['checksum'], t
    a = np.load(f"{d}/{t['file']}")
    assert a.dtype == np.dtype(t['dtype']) and list(a.shape) == t['shape'], (t, a.dtype, a.shape)
names = [t['name'] for t in m['tensors']]
assert 'params/actor/W' in names and 'optim/critic/encoder/m' in names and 'optim/actor/steps' in names, names
w = np.load(f"{d}/{[t['file'] for t in m['tensors'] if t['name'] == 'params/actor/W'][0]}")
assert w.shape == (8, 4), w.shape
print(repr(float(w[2, 1])))
)", ckpt, out);
  REQUIRE_MESSAGE(rc == 0, kNeedsNumpy);
  // A (cols, rows) npy of a rows x cols matrix: w[c, r] == W(r, c).
  const ParamRef W{model.store.find_group("actor"), 0, 4, 8};
  std::ifstream in(out);
  double python_value = 0;
  in >> python_value;
  CHECK(python_value == double(model.store.value(W)(1, 2)));
}

TEST_CASE("a flipped byte in a checkpoint file fails its checksum, naming the file") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model());
  const std::string file = file_of(ckpt, "params/critic/W");
  for (const bool in_header : {false, true}) {
    CAPTURE(in_header);
    edit_bytes(ckpt / file, [&](std::vector<char>& b) { b[in_header ? 20 : b.size() - 3] ^= 0x10; });
    const std::string message = error_of<CheckpointError>([&] { CheckpointReader r(ckpt); });
    CHECK(contains(message, "checkpoint '" + ckpt.string() + "'"));
    CHECK(contains(message, "file '" + file + "' (tensor 'params/critic/W'): checksum: expected fnv1a64:"));
    CHECK(contains(message, "(the file is corrupt)"));
    edit_bytes(ckpt / file, [&](std::vector<char>& b) { b[in_header ? 20 : b.size() - 3] ^= 0x10; });
    CHECK_NOTHROW(CheckpointReader{ckpt});
  }
}

TEST_CASE("every truncation of a checkpoint file fails cleanly") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model());
  const std::string file = file_of(ckpt, "params/encoder/W");
  const std::vector<char> original = detail::read_binary_file(ckpt / file);
  for (std::size_t len = 0; len < original.size(); len += 7) {
    CAPTURE(len);
    edit_bytes(ckpt / file, [&](std::vector<char>& b) { b.assign(original.begin(), original.begin() + std::ptrdiff_t(len)); });
    CHECK(contains(error_of<CheckpointError>([&] { CheckpointReader r(ckpt); }),
                   "file '" + file + "' (tensor 'params/encoder/W'): size: expected " + std::to_string(original.size()) +
                       " bytes, found " + std::to_string(len) + " (truncated)"));
  }
  fs::remove(ckpt / file);
  const std::string missing = error_of<CheckpointError>([&] { CheckpointReader r(ckpt); });
  CHECK(contains(missing, file));
  CHECK(contains(missing, "No such file"));
  CHECK(contains(error_of<CheckpointError>([&] { CheckpointReader r(dir / "nowhere"); }), "no such checkpoint directory"));
}

TEST_CASE("a corrupt or inconsistent manifest fails naming manifest.json and the field") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model());
  const std::vector<char> manifest_bytes = detail::read_binary_file(ckpt / "manifest.json");
  const std::string manifest(manifest_bytes.begin(), manifest_bytes.end());
  struct Case {
    std::function<void(json&)> edit;
    std::string message;
  };
  const std::vector<Case> cases = {
      {[](json& m) { m["schema_version"] = 2; }, "manifest.json: field 'schema_version': expected 1, found 2 (written by a newer cider)"},
      {[](json& m) { m["format"] = "other"; }, "field 'format': expected \"cider-checkpoint\", found \"other\""},
      {[](json& m) { m.erase("tensors"); }, "manifest.json: missing field 'tensors'"},
      {[](json& m) { m["meta"] = 5; }, "field 'meta': expected a JSON object"},
      {[](json& m) { m["tensors"][1]["dtype"] = "float16"; }, "tensors[1]: field 'dtype': expected float32, float64"},
      {[](json& m) { m["tensors"][1]["shape"] = json::array({-1}); }, "tensors[1]: field 'shape': expected an array of at most 64 non-negative integers, found [-1]"},
      {[](json& m) { m["tensors"][0]["shape"] = {1, 40}; }, "the manifest says (1, 40) float32, the file holds (5, 8) float32"},
      {[](json& m) { m["tensors"][0]["dtype"] = "int32"; }, "the manifest says (5, 8) int32, the file holds (5, 8) float32"},
      {[](json& m) { m["tensors"][0]["file"] = "../escape.npy"; }, "tensors[0]: field 'file': expected a unique plain .npy file name"},
      {[](json& m) { m["tensors"][1]["name"] = m["tensors"][0]["name"]; }, "tensors[1]: tensor name 'params/encoder/W' appears twice"},
      {[](json& m) { m["tensors"][2]["bytes"] = "many"; }, "tensors[2]: field 'bytes': expected a non-negative integer in range, found \"many\""},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    CAPTURE(i);
    edit_manifest(ckpt, cases[i].edit);
    const std::string message = error_of<CheckpointError>([&] { CheckpointReader r(ckpt); });
    CHECK_MESSAGE(contains(message, cases[i].message), message);
    std::ofstream(ckpt / "manifest.json") << manifest;
  }
  std::ofstream(ckpt / "manifest.json") << manifest.substr(0, 100);
  const std::string message = error_of<CheckpointError>([&] { CheckpointReader r(ckpt); });
  CHECK(contains(message, "manifest.json: invalid JSON at byte"));
  CHECK(contains(message, "line"));
}

TEST_CASE("commit replaces an existing checkpoint atomically and leaves no temporary directories") {
  TempDir dir("checkpoint-");
  const std::int64_t one = 1, two = 2;
  CheckpointWriter first(dir / "ckpt");
  first.add_scalar("x", one).add_scalar("only_in_first", one);
  first.commit();
  CHECK_THROWS_AS(first.commit(), std::logic_error);
  CheckpointWriter second(dir / "ckpt");
  second.add_scalar("x", two).add_scalar("only_in_second", two);
  second.commit();

  CHECK(dir.entries() == std::set<std::string>{"ckpt"});
  const CheckpointReader r(dir / "ckpt");
  CHECK(r.names() == std::vector<std::string>{"x", "only_in_second"});
  CHECK(r.scalar<std::int64_t>("x") == 2);
  std::set<std::string> files;
  for (const auto& e : fs::directory_iterator(dir / "ckpt")) files.insert(e.path().filename().string());
  CHECK(files == std::set<std::string>{"manifest.json", "x.npy", "only_in_second.npy"});
}

TEST_CASE("a commit that fails midway leaves the previous checkpoint intact and no temporary directory") {
  TempDir dir("checkpoint-");
  const Model<float> model = trained_model();
  const fs::path ckpt = save_trained(dir, model);
  const std::vector<float> big(100000, 1.f);
  CheckpointWriter w(ckpt);
  w.add("big", {big.size()}, big.data());

  // Writes past 64 KiB fail with EFBIG (SIGXFSZ ignored); the limit is restored afterwards.
  rlimit saved{};
  REQUIRE(getrlimit(RLIMIT_FSIZE, &saved) == 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = saved;
  small.rlim_cur = 64 * 1024;
  REQUIRE(setrlimit(RLIMIT_FSIZE, &small) == 0);
  const std::string message = error_of<CheckpointError>([&] { w.commit(); });
  setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, old_handler);

  CHECK(contains(message, "cannot write"));
  CHECK(contains(message, "big.npy"));
  CHECK(dir.entries() == std::set<std::string>{"ckpt"});
  Model<float> loaded;
  const json meta = load_checkpoint(ckpt, loaded.store, loaded.adams());
  CHECK(meta == json{{"step", 3}});
  CHECK(loaded.snapshot() == model.snapshot());
}

TEST_CASE("commit refuses to replace something that is not a checkpoint") {
  TempDir dir("checkpoint-");
  fs::create_directory(dir / "precious");
  std::ofstream(dir / "precious" / "notes.txt") << "keep me";
  std::ofstream(dir / "file") << "keep me too";
  for (const char* target : {"precious", "file"}) {
    CheckpointWriter w(dir / target);
    w.add_scalar("x", 1.0);
    CHECK(contains(error_of<CheckpointError>([&] { w.commit(); }), "refusing to replace"));
  }
  CHECK(dir.entries() == std::set<std::string>{"precious", "file"});
  CHECK(fs::file_size(dir / "precious" / "notes.txt") == 7);
  fs::create_directory(dir / "empty");
  CheckpointWriter w(dir / "empty");
  w.add_scalar("x", 1.0);
  CHECK_NOTHROW(w.commit());
  CHECK(CheckpointReader(dir / "empty").scalar<double>("x") == 1.0);
}

TEST_CASE("ParamStore and Adam round trip bit-exactly and training resumes identically") {
  TempDir dir("checkpoint-");
  Model<float> model = trained_model();
  const fs::path ckpt = save_trained(dir, model);

  Model<float> loaded;
  loaded.randomise(99);
  loaded.critic_opt->set_lr(1e-2);
  const float* const buffer = loaded.store.values(0).data();
  const json meta = load_checkpoint(ckpt, loaded.store, loaded.adams());
  CHECK(meta == json{{"step", 3}});
  CHECK(loaded.snapshot() == model.snapshot());
  CHECK(loaded.critic_opt->steps() == 3);
  CHECK(loaded.store.values(0).data() == buffer);

  model.train(2, 7);
  loaded.train(2, 7);
  CHECK(loaded.snapshot() == model.snapshot());

  Model<double> md;
  md.randomise(3);
  md.train(2, 4);
  save_checkpoint(dir / "double", md.store, md.const_adams());
  Model<double> ld;
  load_checkpoint(dir / "double", ld.store, ld.adams());
  CHECK(ld.snapshot() == md.snapshot());
}

TEST_CASE("a shape mismatch names the tensor and both shapes and leaves the model untouched") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model(12));
  Model<float> other(10);  // critic W is 1 x 10: npy (10, 1); the checkpoint has (12, 1)
  other.randomise(5);
  other.train(1, 6);
  const std::vector<char> before = other.snapshot();
  const std::string message = error_of<CheckpointError>([&] { load_checkpoint(ckpt, other.store, other.adams()); });
  CHECK(contains(message, "tensor 'params/critic/W': the model expects (10, 1) float32, the checkpoint has (12, 1) float32"));
  CHECK(other.snapshot() == before);
}

TEST_CASE("a dtype mismatch names both dtypes and leaves the model untouched") {
  TempDir dir("checkpoint-");
  Model<double> md;
  md.randomise(3);
  save_checkpoint(dir / "double", md.store, md.const_adams());
  Model<float> model = trained_model();
  const std::vector<char> before = model.snapshot();
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(dir / "double", model.store, model.adams()); }),
                 "tensor 'params/encoder/W': the model expects (5, 8) float32, the checkpoint has (5, 8) float64"));
  CHECK(model.snapshot() == before);
}

TEST_CASE("a missing or extra tensor fails and leaves the model untouched") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model(12, false));
  Model<float> bigger(12, true);
  bigger.randomise(4);
  const std::vector<char> before = bigger.snapshot();
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(ckpt, bigger.store, bigger.adams()); }),
                 "missing tensor 'params/temperature/rho': the model expects (1, 1) float32, the checkpoint has none"));
  CHECK(bigger.snapshot() == before);

  save_checkpoint(dir / "with_temperature", bigger.store, bigger.const_adams());
  Model<float> smaller = trained_model(12, false);
  const std::vector<char> smaller_before = smaller.snapshot();
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(dir / "with_temperature", smaller.store, smaller.adams()); }),
                 "extra tensor 'params/temperature/rho' ((1, 1) float32): the model has no such tensor"));
  CHECK(smaller.snapshot() == smaller_before);
}

TEST_CASE("an optimiser mismatch after valid parameters leaves parameters and optimisers untouched") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model());
  Model<float> model(12, false, 0.5);
  model.randomise(8);
  const std::vector<char> before = model.snapshot();
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(ckpt, model.store, model.adams()); }),
                 "optimiser 'critic': beta1: the model has 0.5, the checkpoint has 0.9"));
  CHECK(model.snapshot() == before);

  Model<float> plain;
  plain.randomise(8);
  const std::vector<char> plain_before = plain.snapshot();
  Adam<float> extra(plain.store, plain.store.mask_of({"actor"}));
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(ckpt, plain.store, {{"critic", plain.critic_opt.get()}, {"temperature", &extra}}); }),
                 "has no optimiser 'temperature' (no tensors under 'optim/temperature/')"));
  Adam<float> wrong_groups(plain.store, plain.store.mask_of({"encoder"}));
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(ckpt, plain.store, {{"critic", &wrong_groups}}); }),
                 "extra tensor 'optim/critic/critic/m' ((13,) float32): optimiser 'critic' has no such tensor"));
  CHECK(plain.snapshot() == plain_before);
}

TEST_CASE("a corrupt checkpoint leaves the model untouched") {
  TempDir dir("checkpoint-");
  const fs::path ckpt = save_trained(dir, trained_model());
  edit_bytes(ckpt / file_of(ckpt, "optim/actor/actor/v"), [](std::vector<char>& b) { b.back() ^= 1; });
  Model<float> model;
  model.randomise(11);
  const std::vector<char> before = model.snapshot();
  CHECK(contains(error_of<CheckpointError>([&] { load_checkpoint(ckpt, model.store, model.adams()); }), "checksum"));
  CHECK(model.snapshot() == before);
}

TEST_CASE("CheckpointRestore applies every staged part only on commit") {
  TempDir dir("checkpoint-");
  const Model<float> saved = trained_model();
  CheckpointWriter w(dir / "ckpt");
  add_params(w, saved.store);
  add_adam(w, "critic", *saved.critic_opt, saved.store);
  w.add_scalar("counters/env_steps", std::int64_t(4242));
  w.commit();

  Model<float> model;
  model.randomise(12);
  const std::vector<char> before = model.snapshot();
  const CheckpointReader reader(dir / "ckpt");
  std::int64_t env_steps = 0;
  {
    CheckpointRestore restore(reader);
    stage_params(restore, model.store);
    stage_adam(restore, "critic", *model.critic_opt, model.store);
    restore.on_commit([&, staged = reader.scalar<std::int64_t>("counters/env_steps")] { env_steps = staged; });
    CHECK_THROWS_AS(stage_adam(restore, "actor", *model.actor_opt, model.store), CheckpointError);
  }
  CHECK(model.snapshot() == before);
  CHECK(env_steps == 0);

  CheckpointRestore restore(reader);
  stage_params(restore, model.store);
  stage_adam(restore, "critic", *model.critic_opt, model.store);
  restore.on_commit([&, staged = reader.scalar<std::int64_t>("counters/env_steps")] { env_steps = staged; });
  CHECK(model.snapshot() == before);
  restore.commit();
  CHECK(env_steps == 4242);
  CHECK(model.store.values(0) == saved.store.values(0));
  CHECK(model.critic_opt->steps() == 3);
  CHECK(model.actor_opt->steps() == 0);
}

TEST_CASE("content_hash depends on the tensors, not on meta") {
  TempDir dir("checkpoint-");
  Model<float> model = trained_model();
  save_checkpoint(dir / "a", model.store, model.const_adams(), json{{"run", 1}});
  save_checkpoint(dir / "b", model.store, {}, json{{"run", 2}});
  model.store.values(1)(0) += 1;
  save_checkpoint(dir / "c", model.store, model.const_adams());
  const CheckpointReader a(dir / "a"), b(dir / "b"), c(dir / "c");
  CHECK(a.content_hash("params") == b.content_hash("params"));
  CHECK(a.content_hash() != b.content_hash());
  CHECK(a.content_hash("params") != c.content_hash("params"));
  CHECK(a.content_hash("optim") == c.content_hash("optim"));
}
