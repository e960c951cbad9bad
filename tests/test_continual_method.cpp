#include <doctest/doctest.h>

#include "cider/algo/interactive_distillation.hpp"
#include "point_reach_family.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <sstream>

using namespace cider;

namespace {

ContinualConfig tiny_config() {
  ContinualConfig c;
  c.rlpd = test::small_rlpd();
  c.trainer.max_env_steps = 800;
  c.trainer.eval_interval = 200;
  c.trainer.eval_episodes = 10;
  c.trainer.log_interval = 0;
  c.archive.capacity = 600;
  c.distill = false;
  c.distill_batch = 64;
  c.eval_sets = 1;
  c.eval_episodes = 10;
  return c;
}

std::vector<StageResult> run(const std::filesystem::path& dir, const ContinualConfig& c, ContinualMethod<float> m) {
  PointReachTasks family(2);
  InteractiveDistillation<float> method(family.tasks(), std::move(m), c, 11, dir, nullptr);
  return method.run();
}

std::vector<StageResult> run(const std::filesystem::path& dir, const ContinualConfig& c) {
  PointReachTasks family(2);
  InteractiveDistillation<float> method(family.tasks(), c, 11, dir, nullptr);
  return method.run();
}

void check_same(const std::vector<StageResult>& a, const std::vector<StageResult>& b) {
  REQUIRE(a.size() == b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    INFO("stage " << k);
    CHECK(a[k].training.env_steps == b[k].training.env_steps);
    CHECK(a[k].eval_sets == b[k].eval_sets);
    CHECK(a[k].teacher_kl == b[k].teacher_kl);
    CHECK(a[k].last_distill_loss == b[k].last_distill_loss);
  }
}

// The default objective with its loss multiplied by `weight`; counts the stages it began.
class ScaledDistillation : public TeacherDistillation<float> {
 public:
  ScaledDistillation(float weight, int batch) : TeacherDistillation<float>(DistillLoss::ReverseKL, TaskSampling::Balanced, batch), weight_(weight) {}
  void begin_stage(const StageContext<float>& ctx) override {
    stages.push_back(ctx.stage);
    TeacherDistillation<float>::begin_stage(ctx);
  }
  std::vector<std::size_t> stages;

 protected:
  Var<float> batch_loss(const GaussianParams<float>& s, Var<float> mean, Var<float> log_std, const std::vector<int>& task) override {
    CHECK(task.size() == std::size_t(s.mean.cols()));
    return scale(TeacherDistillation<float>::batch_loss(s, mean, log_std, task), weight_);
  }

 private:
  float weight_;
};

}  // namespace

TEST_CASE("CIDER and Finetune+Replay composed of parts run exactly as the config's flags choose them") {
  test::TempDir dir("cider_method_parts");
  ContinualConfig flags = tiny_config();
  flags.distill = true;
  ContinualMethod<float> cider;
  cider.retention = std::make_shared<TeacherDistillation<float>>(DistillLoss::ReverseKL, TaskSampling::Balanced, flags.distill_batch);
  const std::vector<StageResult> by_flags = run(dir / "flags", flags);
  check_same(by_flags, run(dir / "parts", tiny_config(), cider));  // the parts decide: tiny_config's distill = false is not consulted
  CHECK(by_flags[1].distill_updates > 0);

  ContinualConfig replay = tiny_config();
  replay.replay_old = true;
  ContinualMethod<float> replay_parts;
  replay_parts.replay = std::make_shared<ArchiveReplay>();
  const std::vector<StageResult> replay_by_flags = run(dir / "replay_flags", replay);
  check_same(replay_by_flags, run(dir / "replay_parts", tiny_config(), replay_parts));
  check_same(run(dir / "finetune", tiny_config()), run(dir / "finetune_parts", tiny_config(), {}));
}

TEST_CASE("a retention objective decides what the distillation stream does: weight 0 leaves the run Finetune's") {
  test::TempDir dir("cider_method_zero");
  const std::vector<StageResult> finetune = run(dir / "finetune", tiny_config());
  auto zero = std::make_shared<ScaledDistillation>(0.0f, 64);
  ContinualMethod<float> m;
  m.retention = zero;
  const std::vector<StageResult> zeroed = run(dir / "zero", tiny_config(), m);
  CHECK(zero->stages == std::vector<std::size_t>{1});  // never in stage 0: nothing to retain yet
  CHECK(zeroed[1].distill_updates > 0);
  CHECK(zeroed[1].last_distill_loss == 0.0);
  for (std::size_t k = 0; k < 2; ++k) CHECK(zeroed[k].eval_sets == finetune[k].eval_sets);
  CHECK(zeroed[1].teacher_kl.size() == 1);

  // Weight 1 is CIDER, bit for bit.
  ContinualConfig flags = tiny_config();
  flags.distill = true;
  flags.distill_batch = 64;
  ContinualMethod<float> one;
  one.retention = std::make_shared<ScaledDistillation>(1.0f, 64);
  check_same(run(dir / "one", tiny_config(), one), run(dir / "cider", flags));
}

TEST_CASE("the retention stream outside a stage with an objective is a clear error") {
  test::TempDir dir("cider_method_outside");
  PointReachTasks family(2);
  InteractiveDistillation<float> method(family.tasks(), tiny_config(), 11, dir.path / "run", nullptr);
  CHECK_THROWS_WITH_AS(method.distill_update(), doctest::Contains("outside a retention stage"), std::logic_error);
  CHECK_THROWS_WITH_AS(TeacherDistillation<float>(DistillLoss::ReverseKL, TaskSampling::Balanced, 0), doctest::Contains("batch must be positive"),
                       std::invalid_argument);
}

namespace {
struct RecordingSink : ProgressSink {
  std::vector<ProgressPoint> points;
  std::vector<std::string> notes;
  void point(const ProgressPoint& p) override { points.push_back(p); }
  void note(const std::string& source, const std::string& text) override { notes.push_back(source + "|" + text); }
};
bool has_metric(const ProgressPoint& p, const std::string& name) {
  for (const ProgressMetric& m : p.metrics)
    if (m.name == name) return true;
  return false;
}
}  // namespace

TEST_CASE("the continual loop reports its progress as values to the sink it is given, and nothing without one") {
  test::TempDir dir("cider_method_progress");
  ContinualConfig c = tiny_config();
  c.distill = true;
  c.trainer.log_interval = 200;
  RecordingSink sink;
  PointReachTasks family(2);
  {
    InteractiveDistillation<float> method(family.tasks(), c, 11, dir.path / "run", &sink);
    method.run();
  }
  REQUIRE(!sink.points.empty());
  long long last_step = -1;
  std::string last_source;
  bool distill_seen_in_stage_0 = false, distill_seen_in_stage_1 = false;
  for (const ProgressPoint& p : sink.points) {
    CHECK((p.phase == "train" || p.phase == "eval"));
    CHECK(p.budget == c.trainer.max_env_steps);
    if (p.source == last_source) CHECK(p.step >= last_step);
    last_source = p.source;
    last_step = p.step;
    CHECK(has_metric(p, "Q"));
    CHECK(has_metric(p, "interventions"));
    (p.source == "reach0" ? distill_seen_in_stage_0 : distill_seen_in_stage_1) |= has_metric(p, "distill");
  }
  CHECK(!distill_seen_in_stage_0);
  CHECK(distill_seen_in_stage_1);
  CHECK(sink.notes.front() == "|=== stage 1/2: reach0 ===");
  CHECK(std::count_if(sink.notes.begin(), sink.notes.end(), [](const std::string& n) { return n.rfind("|stage 2 (reach1)", 0) == 0; }) == 1);

  RecordingSink resumed;
  InteractiveDistillation<float> again(family.tasks(), c, 11, dir.path / "run", &resumed);
  again.run();
  CHECK(resumed.points.empty());
  CHECK(resumed.notes == std::vector<std::string>{"|resumed " + (dir.path / "run").string() + " after stage 2"});
}

TEST_CASE("StreamProgress prints a point as one line of named values and a note with its source") {
  std::ostringstream out;
  StreamProgress s(out);
  ProgressPoint p;
  p.source = "reach0";
  p.phase = "eval";
  p.step = 300;
  p.budget = 1000;
  p.metrics = {{"ep", 12}, {"eval", 0.85}, {"alpha", 0.00125}};
  p.elapsed_seconds = 12.34;
  p.remaining_seconds = 28.7;
  s.point(p);
  s.note("reach0", "criterion met");
  s.note("", "=== stage 1/2 ===");
  CHECK(out.str() == "[reach0] eval step 300/1000 | ep 12 eval 0.85 alpha 0.00125 | 12.3 s, <= 28.7 s left\n[reach0] criterion met\n=== stage 1/2 ===\n");
}
