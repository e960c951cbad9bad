#include <doctest/doctest.h>

#include "../examples/continual/online_methods.hpp"  // the drivers' methods by name
#include "../examples/continual/presets.hpp"
#include "cider/continual/continual_config_json.hpp"
#include "cider/continual/continual_loop.hpp"
#include "cider/continual/methods.hpp"
#include "point_reach_family.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <map>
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
  c.eval_sets = 1;
  c.eval_episodes = 10;
  return c;
}

TeacherDistillationConfig tiny_distillation() {
  TeacherDistillationConfig d;
  d.batch = 64;
  return d;
}

std::vector<StageResult> run(const std::filesystem::path& dir, ContinualMethod<float> m, const ContinualConfig& c = tiny_config()) {
  PointReachTasks family(2);
  ContinualLoop<float> method(family.tasks(), std::move(m), c, 11, dir, nullptr);
  return method.run();
}

void check_same(const std::vector<StageResult>& a, const std::vector<StageResult>& b) {
  REQUIRE(a.size() == b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    INFO("stage " << k);
    CHECK(a[k].training.env_steps == b[k].training.env_steps);
    CHECK(a[k].eval_sets == b[k].eval_sets);
    CHECK(a[k].retention_updates == b[k].retention_updates);
    CHECK(a[k].drift == b[k].drift);
    CHECK(a[k].last_retention_loss == b[k].last_retention_loss);
  }
}

// Teacher distillation that counts the stages it began.
class CountingDistillation : public TeacherDistillation<float> {
 public:
  using TeacherDistillation<float>::TeacherDistillation;
  void begin_stage(const StageContext<float>& ctx) override {
    stages.push_back(ctx.stage);
    TeacherDistillation<float>::begin_stage(ctx);
  }
  std::vector<std::size_t> stages;
};

}  // namespace

// A user's method, written as the library's are (like the guide's custom_retention snippet): a
// function composing parts, here CIDER with a loss that counts each task's columns, and
// Finetune+Replay's replay policy.
namespace user {
using namespace cider;

template <class T>
ContinualMethod<T> counted_cider_with_replay(TeacherDistillationConfig config, std::shared_ptr<std::map<std::string, long long>> columns) {
  ContinualMethod<T> m = methods::cider<T>(config, [columns, loss = config.loss](const DistillationBatch<T>& b) {
    for (std::size_t j = 0; j < b.column_archive.size(); ++j) ++(*columns)[b.task(j)];
    return distill_loss(loss, b);
  });
  m.replay = methods::replay<T>().replay;
  return m;
}
}  // namespace user

TEST_CASE("a user's method composed of the library's parts runs through the loop") {
  test::TempDir dir("cider_method_user");
  auto columns = std::make_shared<std::map<std::string, long long>>();
  ContinualConfig c = tiny_config();
  c.archive.capacity = 0;  // replay every old transition
  const std::vector<StageResult> mine = run(dir / "mine", user::counted_cider_with_replay<float>(tiny_distillation(), columns), c);
  CHECK(mine[0].retention_updates == 0);
  CHECK(mine[1].retention_updates > 0);
  CHECK(mine[1].drift.size() == 1);
  CHECK(*columns == std::map<std::string, long long>{{"reach0", mine[1].retention_updates * tiny_distillation().batch}});
  CHECK(mine[1].training.env_steps > 0);

  // A loss of the batch's per-task constants: with unit weights, CIDER bit for bit.
  const auto unit_weights = [](const DistillationBatch<float>& b) {
    const Var<float> kl = gaussian_kl(b.student.mean, b.student.log_std, b.teacher_mean, b.teacher_log_std);
    return mean(mul(kl, b.by_task([](const std::string&) { return 1.0f; })));
  };
  check_same(run(dir / "unit", methods::cider<float>(tiny_distillation(), unit_weights)), run(dir / "cider", methods::cider<float>(tiny_distillation())));
}

TEST_CASE("methods::cider from a JSON config is the method the drivers build for their preset") {
  test::TempDir dir("cider_method_driver");
  RunConfig driver = with_preset(RunConfig{}, point_reach_presets().quick);
  driver.loop = tiny_config();
  const OnlineMethod* cider = find_online_method("cider");
  REQUIRE(cider);
  cider->configure(driver, BaselineOptions{});
  CHECK(driver.distill);
  CHECK(!driver.replay_old);
  const ContinualMethod<float> theirs = cider->build(driver, BaselineOptions{}).method;

  TeacherDistillationConfig mine;
  read_config(json::parse(R"({"distill_ratio": 1, "distill_batch": 128, "distill_lr": 3e-4, "loss": "reverse_kl", "sampling": "balanced"})"),
              "config", mine);
  const ContinualMethod<float> ours = methods::cider<float>(mine);
  const auto* a = dynamic_cast<const TeacherDistillation<float>*>(theirs.retention.get());
  const auto* b = dynamic_cast<const TeacherDistillation<float>*>(ours.retention.get());
  REQUIRE(a);
  REQUIRE(b);
  CHECK(a->config().batch == 128);  // the quick preset's
  CHECK(write_fields(a->config()) == write_fields(b->config()));
  CHECK(a->updates_per_learner_step() == b->updates_per_learner_step());
  CHECK(a->adam().lr == b->adam().lr);
  CHECK(!theirs.replay);
  CHECK(!theirs.regulariser);
  check_same(run(dir / "theirs", theirs), run(dir / "ours", ours));

  // The drivers' other methods are the library's compositions; the config's flags describe them.
  for (const auto& [name, retention, replay, regulariser] :
       {std::tuple{"finetune", false, false, false}, std::tuple{"replay", false, true, false}, std::tuple{"ewc", false, false, true},
        std::tuple{"experts", false, false, false}}) {
    CAPTURE(name);
    const OnlineMethod* m = find_online_method(name);
    REQUIRE(m);
    RunConfig c;
    m->configure(c, BaselineOptions{});
    const MethodRun r = m->build(c, BaselineOptions{});
    CHECK(bool(r.method.retention) == retention);
    CHECK(bool(r.method.replay) == replay);
    CHECK(bool(r.method.regulariser) == regulariser);
    CHECK(c.distill == retention);
    CHECK(c.replay_old == replay);
    CHECK(bool(r.hooks.after_training) == (std::string(name) == "experts"));
  }
  CHECK(!find_online_method("bc"));
  RunConfig finetune;
  find_online_method("finetune")->configure(finetune, BaselineOptions{});
  CHECK_THROWS_WITH_AS(run_config_from_json(json{{"distill", true}}, finetune, "run.json"),
                       doctest::Contains("run.json: config.distill: true does not describe the method"), std::invalid_argument);
  CHECK(run_config_from_json(json{{"distill", false}, {"distill_ratio", 2.0}}, finetune).distillation.ratio == 2.0);
}

TEST_CASE("a retention objective decides what the distillation stream does: weight 0 leaves the run Finetune's") {
  test::TempDir dir("cider_method_zero");
  const std::vector<StageResult> finetune = run(dir / "finetune", methods::finetune<float>());
  const auto scaled = [](float weight) {
    return [weight](const DistillationBatch<float>& b) {
      CHECK(b.column_archive.size() == std::size_t(b.student.mean.cols()));
      return scale(distill_loss(DistillLoss::ReverseKL, b), weight);
    };
  };
  auto zero = std::make_shared<CountingDistillation>(tiny_distillation(), scaled(0.0f));
  ContinualMethod<float> m;
  m.retention = zero;
  const std::vector<StageResult> zeroed = run(dir / "zero", m);
  CHECK(zero->stages == std::vector<std::size_t>{1});  // never in stage 0: nothing to retain yet
  CHECK(zeroed[1].retention_updates > 0);
  CHECK(zeroed[1].last_retention_loss == 0.0);
  for (std::size_t k = 0; k < 2; ++k) CHECK(zeroed[k].eval_sets == finetune[k].eval_sets);
  CHECK(zeroed[1].drift.size() == 1);

  // Weight 1 is CIDER, bit for bit.
  check_same(run(dir / "one", methods::cider<float>(tiny_distillation(), scaled(1.0f))), run(dir / "cider", methods::cider<float>(tiny_distillation())));
}

TEST_CASE("the retention stream outside a stage with an objective is a clear error") {
  test::TempDir dir("cider_method_outside");
  PointReachTasks family(2);
  ContinualLoop<float> method(family.tasks(), methods::finetune<float>(), tiny_config(), 11, dir.path / "run", nullptr);
  CHECK_THROWS_WITH_AS(method.retention_update(), doctest::Contains("outside a retention stage"), std::logic_error);
  TeacherDistillationConfig zero_batch;
  zero_batch.batch = 0;
  CHECK_THROWS_WITH_AS(TeacherDistillation<float>{zero_batch}, doctest::Contains("distill_batch"), std::invalid_argument);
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
  c.trainer.log_interval = 200;
  RecordingSink sink;
  PointReachTasks family(2);
  {
    ContinualLoop<float> method(family.tasks(), methods::cider<float>(tiny_distillation()), c, 11, dir.path / "run", &sink);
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
  ContinualLoop<float> again(family.tasks(), methods::cider<float>(tiny_distillation()), c, 11, dir.path / "run", &resumed);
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
