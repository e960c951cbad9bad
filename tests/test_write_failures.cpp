// Failed writes (issue 13): a checkpoint write that fails (a full disk, an I/O error) leaves the
// previous checkpoint intact, removes its temporary files and says what happened (the OS error
// and the file); a continual run whose end-of-stage save failed resumes when re-run. The failures
// are injected (detail::write_fault_hook) at every step of a write, and, where the machine allows
// mounting one, produced by a real full file system (a 64 KiB tmpfs).
#include <doctest/doctest.h>

#include "cider/continual/continual_loop.hpp"
#include "cider/continual/methods.hpp"
#include "cider/data/model_checkpoint.hpp"
#include "point_reach_family.hpp"
#include "test_util.hpp"

#include <sys/mount.h>

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace fs = std::filesystem;
using namespace cider;
using test::contains;

namespace {

// A model of n values, all equal to `value`.
ParamStore<float> model(Eigen::Index n, float value) {
  ParamStore<float> s;
  s.add("net", "w", n, 1);
  s.values(0).setConstant(value);
  return s;
}

// The value held by the checkpoint at `dir` (its model must have one constant value).
float saved_value(const fs::path& dir, Eigen::Index n) {
  ParamStore<float> s = model(n, -1);
  load_checkpoint(dir, s);
  CHECK(s.values(0).minCoeff() == s.values(0).maxCoeff());
  return s.values(0)(0);
}

// Names in `dir` that a writer left behind (".<name>.tmp-*", ".<name>.old-*").
std::vector<std::string> leftovers(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().front() == '.') out.push_back(e.path().filename().string());
  return out;
}

// Installs a fault hook for the scope of the object.
struct ScopedFault {
  explicit ScopedFault(detail::WriteFaultHook hook) { detail::write_fault_hook() = std::move(hook); }
  ~ScopedFault() { detail::write_fault_hook() = nullptr; }
};

// A tmpfs of `bytes` mounted on a fresh directory, unmounted on destruction; mounted() is false
// where the process may not mount (not root, a container without CAP_SYS_ADMIN).
struct SmallTmpfs {
  fs::path dir;
  bool ok = false;
  std::string why;
  SmallTmpfs(const test::TempDir& parent, std::size_t bytes) : dir(parent / "tmpfs") {
    fs::create_directories(dir);
    const std::string options = "size=" + std::to_string(bytes);
    ok = ::mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) == 0;
    if (!ok) why = std::strerror(errno);
  }
  ~SmallTmpfs() {
    if (ok) ::umount(dir.c_str());
  }
};

}  // namespace

TEST_CASE("write failures: at every step of a checkpoint write, the previous checkpoint stays intact and the error says why") {
  test::TempDir dir("cider_write_fail");
  const fs::path ckpt = dir / "ckpt";
  save_checkpoint(ckpt, model(64, 1.0f));
  struct Case {
    const char* step;
    int skip;  // steps of that kind that pass before the failure
    int err;
    const char* message;
  };
  for (const Case c : {Case{"write", 0, ENOSPC, "No space left on device"}, Case{"write", 3, ENOSPC, "No space left on device"},
                       Case{"fsync", 1, EIO, "Input/output error"}, Case{"rename", 0, ENOSPC, "No space left on device"}}) {
    INFO("failing step " << c.step << " after " << c.skip << " passed");
    int seen = 0;
    std::string failed_file;
    const ScopedFault fault([&](const fs::path& file, const char* step) {
      if (std::strcmp(step, c.step) != 0 || seen++ < c.skip) return 0;
      failed_file = file.filename().string();
      return c.err;
    });
    const std::string e = test::error_of<CheckpointError>([&] { save_checkpoint(ckpt, model(64, 2.0f)); });
    CHECK(contains(e, c.message));
    CHECK(contains(e, "'" + ckpt.string() + "'"));  // the checkpoint
    REQUIRE(!failed_file.empty());
    CHECK(contains(e, failed_file));                // and the file whose step failed
    CHECK(saved_value(ckpt, 64) == 1.0f);
    CHECK(leftovers(dir.path).empty());
  }
  save_checkpoint(ckpt, model(64, 3.0f));  // once the disk has room again, the next save works
  CHECK(saved_value(ckpt, 64) == 3.0f);
}

TEST_CASE("write failures: a really full file system (a 64 KiB tmpfs) keeps the previous checkpoint and reports ENOSPC") {
  test::TempDir dir("cider_tmpfs");
  const SmallTmpfs tmpfs(dir, 64 * 1024);
  if (!tmpfs.ok) {
    MESSAGE("cannot mount a tmpfs here (" << tmpfs.why << "): the injected failures above stand in for it");
    return;
  }
  const fs::path ckpt = tmpfs.dir / "ckpt";
  save_checkpoint(ckpt, model(1024, 1.0f));  // 4 KiB: fits
  const std::string e = test::error_of<CheckpointError>([&] { save_checkpoint(ckpt, model(32 * 1024, 2.0f)); });  // 128 KiB
  CHECK(contains(e, "No space left on device"));
  CHECK(contains(e, ".npy"));
  CHECK(saved_value(ckpt, 1024) == 1.0f);
  CHECK(leftovers(tmpfs.dir).empty());
  save_checkpoint(ckpt, model(1024, 3.0f));  // the failed write's space was given back
  CHECK(saved_value(ckpt, 1024) == 3.0f);
}

TEST_CASE("write failures: a continual run whose end-of-stage save failed resumes when re-run and ends as an uninterrupted run") {
  test::TempDir dir("cider_stage_save_fail");
  ContinualConfig cfg;
  cfg.rlpd = test::small_rlpd();
  cfg.trainer.max_env_steps = 300;
  cfg.trainer.eval_interval = 150;
  cfg.trainer.eval_episodes = 5;
  cfg.trainer.log_interval = 0;
  cfg.eval_sets = 1;
  cfg.eval_episodes = 5;
  TeacherDistillationConfig distillation;
  distillation.batch = 64;
  std::vector<StageResult> straight;
  std::vector<float> straight_params;
  {
    PointReachTasks family(2);
    ContinualLoop<float> method(family.tasks(), methods::cider<float>(distillation), cfg, 4, dir / "straight", nullptr);
    straight = method.run();
    const auto& v = method.learner().model().store.values(0);
    straight_params.assign(v.data(), v.data() + v.size());
  }
  {
    // The learner's save after stage 2 fails (its archive is already written): the disk is full.
    int learner_saves = 0;
    const ScopedFault fault([&](const fs::path& file, const char* step) {
      const bool learner_manifest = file.filename() == "manifest.json" && contains(file.parent_path().filename().string(), ".learner.tmp-");
      return learner_manifest && std::strcmp(step, "fsync") == 0 && ++learner_saves == 2 ? ENOSPC : 0;
    });
    PointReachTasks family(2);
    ContinualLoop<float> method(family.tasks(), methods::cider<float>(distillation), cfg, 4, dir / "interrupted", nullptr);
    CHECK_THROWS_WITH_AS(method.run(), doctest::Contains("No space left on device"), CheckpointError);
    REQUIRE(learner_saves == 2);
  }
  PointReachTasks family(2);
  ContinualLoop<float> resumed(family.tasks(), methods::cider<float>(distillation), cfg, 4, dir / "interrupted", nullptr);
  const auto& results = resumed.run();  // before the fix: "2 archives for 1 completed stages"
  REQUIRE(results.size() == 2);
  CHECK(resumed.archives().size() == 2);
  for (std::size_t k = 0; k < 2; ++k) {
    INFO("stage " << k);
    CHECK(results[k].training.env_steps == straight[k].training.env_steps);
    CHECK(results[k].eval_sets == straight[k].eval_sets);
    CHECK(results[k].retention_updates == straight[k].retention_updates);
    CHECK(results[k].drift == straight[k].drift);
  }
  const auto& v = resumed.learner().model().store.values(0);
  CHECK(std::vector<float>(v.data(), v.data() + v.size()) == straight_params);
}

TEST_CASE("write failures: the next write removes the temporaries of a killed writer and keeps a live writer's") {
  test::TempDir dir("cider_stale_temporaries");
  save_checkpoint(dir / "ckpt", model(8, 1.0f));
  // A pid above the kernel's limit names no process: the writer that left these was killed.
  long pid_max = 4194304;
  if (std::FILE* f = std::fopen("/proc/sys/kernel/pid_max", "r")) {
    if (std::fscanf(f, "%ld", &pid_max) != 1) pid_max = 4194304;
    std::fclose(f);
  }
  const std::string dead = std::to_string(pid_max + 1) + "-0123456789abcdef";
  const std::string live = std::to_string(long(::getppid())) + "-fedcba9876543210";  // the parent of this test runs
  for (const std::string& n : {".ckpt.tmp-" + dead, ".ckpt.old-" + dead, ".ckpt.tmp-" + live}) {
    fs::create_directories(dir / n);
    std::ofstream(dir / n / "half-written.npy") << "partial";
  }
  std::ofstream(dir / (".report.json.tmp-" + dead)) << "{";
  fs::create_directories(dir / ".ckpt.tmp-notapid");  // not a writer's name: not touched
  std::ofstream(dir / "report.json") << "{}";

  save_checkpoint(dir / "ckpt", model(8, 2.0f));
  std::vector<std::string> left = leftovers(dir.path);
  std::sort(left.begin(), left.end());
  CHECK(left == std::vector<std::string>{".ckpt.tmp-" + live, ".ckpt.tmp-notapid", ".report.json.tmp-" + dead});
  CHECK(saved_value(dir / "ckpt", 8) == 2.0f);

  write_json_file(dir / "report.json", json{{"ok", true}});  // the file writer clears its own name's temporaries
  left = leftovers(dir.path);
  std::sort(left.begin(), left.end());
  CHECK(left == std::vector<std::string>{".ckpt.tmp-" + live, ".ckpt.tmp-notapid"});
}
