// cider::metrics: the TensorBoard event files and JSON lines a MetricsSink writes, read back
// here with this file's own framing reader and CRC-32C (bitwise, independent of the library's
// table) and decoded with protobuf; a writer killed mid-run (a forked child that SIGKILLs itself,
// or is killed at a random moment); a resumed writer.
#include "../test_util.hpp"

#include "cider_metrics/crc32c.hpp"
#include "cider_metrics/event_file.hpp"
#include "cider_metrics/metrics_sink.hpp"
#include "cider_tensorboard.pb.h"

#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

namespace {

using namespace cider;
using cider::test::TempDir;
namespace fs = std::filesystem;

// --- an independent reader --------------------------------------------------------------------

std::uint32_t bitwise_crc32c(const unsigned char* p, std::size_t n) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int b = 0; b < 8; ++b) crc = (crc >> 1) ^ (0x82F63B78u & (0u - (crc & 1u)));
  }
  return crc ^ 0xFFFFFFFFu;
}
std::uint32_t masked(const unsigned char* p, std::size_t n) {
  const std::uint32_t c = bitwise_crc32c(p, n);
  return ((c >> 15) | (c << 17)) + 0xA282EAD8u;
}

std::string slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Frames {
  std::vector<std::string> payloads;
  int length_crc_failures = 0, data_crc_failures = 0;
  bool cut_short = false;  // the file ends inside a record
  std::size_t whole_bytes = 0, file_bytes = 0;
};

// Every record of an event file: length (u64 LE), masked CRC of the length, data, masked CRC of
// the data. Stops at the end, at a record cut short, or at a failed CRC (counted).
Frames read_frames(const fs::path& file) {
  const std::string bytes = slurp(file);
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  auto le = [&](std::size_t at, int n) {
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= std::uint64_t(b[at + std::size_t(i)]) << (8 * i);
    return v;
  };
  Frames f;
  f.file_bytes = bytes.size();
  std::size_t at = 0;
  while (at < bytes.size()) {
    if (bytes.size() - at < 12) {
      f.cut_short = true;
      break;
    }
    const std::uint64_t len = le(at, 8);
    if (std::uint32_t(le(at + 8, 4)) != masked(b + at, 8)) {
      ++f.length_crc_failures;
      break;
    }
    if (len + 16 > bytes.size() - at) {
      f.cut_short = true;
      break;
    }
    if (std::uint32_t(le(at + 12 + len, 4)) != masked(b + at + 12, std::size_t(len))) {
      ++f.data_crc_failures;
      break;
    }
    f.payloads.push_back(bytes.substr(at + 12, std::size_t(len)));
    at += 16 + std::size_t(len);
    f.whole_bytes = at;
  }
  return f;
}

using Key = std::pair<std::string, long long>;  // (tag, step)

struct Decoded {
  std::map<Key, float> values;
  int duplicates = 0;  // (tag, step) pairs seen more than once
  std::string first_duplicate;
  int events = 0;
  std::vector<std::pair<long long, std::string>> steps_in_order;  // (step, tag)
};

// Decodes every record with protobuf: the first must be the file version, the others scalar summaries.
Decoded decode_all(const Frames& f) {
  Decoded d;
  REQUIRE(!f.payloads.empty());
  for (std::size_t i = 0; i < f.payloads.size(); ++i) {
    cider::tensorboard::Event ev;
    REQUIRE_MESSAGE(ev.ParseFromString(f.payloads[i]), "record " << i << " is not an Event");
    CHECK(ev.wall_time() > 1.5e9);  // seconds since the epoch, after 2017
    if (i == 0) {
      CHECK(ev.has_file_version());
      CHECK(ev.file_version() == "brain.Event:2");
      CHECK(!ev.has_summary());
      continue;
    }
    CHECK_MESSAGE(ev.has_summary(), "record " << i);
    CHECK(!ev.has_file_version());
    ++d.events;
    for (const auto& v : ev.summary().value()) {
      CHECK_MESSAGE(v.has_simple_value(), v.tag());
      d.steps_in_order.emplace_back(ev.step(), v.tag());
      if (!d.values.emplace(Key{v.tag(), ev.step()}, v.simple_value()).second) {
        if (d.duplicates++ == 0) d.first_duplicate = v.tag() + " @ " + std::to_string(ev.step());
      }
    }
  }
  return d;
}

struct JsonLines {
  std::map<Key, double> values;
  std::map<Key, std::size_t> stage;
  int duplicates = 0;
  bool last_line_cut = false;
};
JsonLines read_jsonl(const fs::path& file) {
  JsonLines j;
  const std::string text = slurp(file);
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t nl = text.find('\n', at);
    if (nl == std::string::npos) {
      j.last_line_cut = true;
      break;
    }
    const nlohmann::json line = nlohmann::json::parse(text.substr(at, nl - at));
    const Key k{line.at("tag").get<std::string>(), line.at("step").get<long long>()};
    CHECK(line.at("wall_time").get<double>() > 1.5e9);
    if (!j.values.emplace(k, line.at("value").is_null() ? std::nan("") : line.at("value").get<double>()).second) ++j.duplicates;
    j.stage[k] = line.at("stage").get<std::size_t>();
    at = nl + 1;
  }
  return j;
}

fs::path the_event_file(const fs::path& folder) {
  std::vector<fs::path> found;
  for (const auto& e : fs::directory_iterator(folder))
    if (e.path().filename().string().rfind("events.out.tfevents.", 0) == 0) found.push_back(e.path());
  REQUIRE(found.size() == 1);
  return found[0];
}

template <class A, class B>
std::string differences(const std::map<Key, A>& got, const std::map<Key, B>& want) {
  std::ostringstream s;
  int shown = 0;
  for (const auto& [k, v] : want) {
    const auto it = got.find(k);
    if (it == got.end()) s << "missing " << k.first << " @ " << k.second << "\n";
    else if (!(it->second == v) && !(std::isnan(double(it->second)) && std::isnan(double(v))))
      s << k.first << " @ " << k.second << ": " << it->second << ", expected " << v << "\n";
    else continue;
    if (++shown > 10) break;
  }
  for (const auto& [k, v] : got)
    if (!want.count(k) && shown++ <= 10) s << "unexpected " << k.first << " @ " << k.second << " = " << v << "\n";
  return s.str();
}

// --- a scripted run ---------------------------------------------------------------------------

// The progress point a trainer would send at `step` of stage k, values made from (k, step, phase).
ProgressPoint make_point(std::size_t k, const std::string& phase, long long step) {
  const double x = double(k) + double(step) / 1000.0 + (phase == "eval" ? 0.5 : 0.0);
  ProgressPoint p;
  p.source = "reach_" + std::to_string(k);
  p.phase = phase;
  p.step = step;
  p.budget = 100000;
  p.metrics = {{"ep", double(step / 10)}, {"train-success(20)", 0.25}, {"eval", 0.1 * x}, {"Q", 1 + x},
               {"critic", 0.01 * x},      {"actor", -x},              {"alpha", 0.002},    {"H", -1.5 - x},
               {"y", 0.9 + x},            {"y-entropy", -0.001 * x}};
  if (k > 0) p.metrics.push_back({"distill", 0.3 / (1 + x)});
  p.metrics.push_back({"interventions", double(step / 7)});
  p.elapsed_seconds = double(step) * 0.01;
  return p;
}

ProgressStage make_stage(std::size_t k, std::size_t stages) {
  ProgressStage s;
  s.stage = k;
  s.stages = stages;
  s.task = "reach_" + std::to_string(k);
  for (std::size_t i = 0; i <= k; ++i) s.success.push_back({"reach_" + std::to_string(i), 1.0 - 0.125 * double(k - i)});
  for (std::size_t i = 0; i < k; ++i) s.drift.push_back({"reach_" + std::to_string(i), 0.01 * double(k + i + 1)});
  s.metrics = {{"env_steps", 1000.0 + double(k)}, {"solved", 1.0}};
  s.wall_seconds = 2.0 + double(k);
  for (std::size_t i = 0; i <= k; ++i) s.run_wall_seconds += 2.0 + double(i);
  return s;
}

// Stage k's calls: `points` points (see point()), then the stage's end.
struct ScriptedRun {
  std::size_t stages = 3;
  int points = 9;
  // The calls of stages [from, to), the last one stopped after `calls_in_last` points (-1: whole).
  void play(ProgressSink& sink, std::size_t from, std::size_t to, int calls_in_last = -1) const {
    for (std::size_t k = from; k < to; ++k) {
      const int n = (k + 1 == to && calls_in_last >= 0) ? calls_in_last : points;
      for (int i = 0; i < n; ++i) sink.point(point(k, i));
      if (n == points) sink.stage(make_stage(k, stages));
    }
  }
  // Group g of three: an evaluation at 100 g + 4 (at 100 g, the step of the training point before
  // it, when g is a multiple of 3), training points at 100 g + 50 and 100 g + 100.
  ProgressPoint point(std::size_t k, int i) const {
    const long long g = i / 3;
    if (i % 3 == 0) return make_point(k, "eval", 100 * g + (g % 3 == 0 ? 0 : 4));
    return make_point(k, "train", 100 * g + 50 * (i % 3));
  }
};

// What the tag scheme makes of a scripted run: the expected (tag, step) -> value, written here
// from the scheme in metrics_sink.hpp, not from its code.
std::map<Key, double> expected_values(const ScriptedRun& run, std::size_t stages_done, int points_in_next = 0) {
  static const std::map<std::string, std::string> tag = {
      {"ep", "episodes"},          {"train-success(20)", "train_success_20"}, {"eval", "eval_success"},
      {"Q", "q_mean"},             {"critic", "critic_loss"},                 {"actor", "actor_loss"},
      {"alpha", "temperature"},    {"H", "entropy"},                          {"y", "td_target"},
      {"y-entropy", "td_target_entropy"}, {"distill", "distill_loss"},        {"interventions", "interventions"}};
  std::map<Key, double> want;
  for (std::size_t k = 0; k <= stages_done && k < run.stages; ++k) {
    const int n = k < stages_done ? run.points : points_in_next;
    for (int i = 0; i < n; ++i) {
      const ProgressPoint p = run.point(k, i);
      for (const ProgressMetric& m : p.metrics) {
        if (m.name == "eval" && p.phase != "eval") continue;                // a training point's stale evaluation
        want.emplace(Key{p.source + "/" + tag.at(m.name), p.step}, m.value);  // emplace: the first value at a step stays
      }
      want.emplace(Key{p.source + "/wall_seconds", p.step}, p.elapsed_seconds);
    }
    if (k >= stages_done) break;
    const ProgressStage s = make_stage(k, run.stages);
    const long long step = (long long)k + 1;
    double sum = 0;
    for (const ProgressMetric& m : s.success) {
      want[{"success/" + m.name, step}] = m.value;
      sum += m.value;
    }
    want[{"success/average", step}] = sum / double(s.success.size());
    for (const ProgressMetric& m : s.drift) want[{"drift/" + m.name, step}] = m.value;
    for (const ProgressMetric& m : s.metrics) want[{"stage/" + m.name, step}] = m.value;
    want[{"stage/wall_seconds", step}] = s.wall_seconds;
    want[{"run/wall_seconds", step}] = s.run_wall_seconds;
    want[{"stage/completed", step}] = double(step);
  }
  return want;
}

std::map<Key, float> as_float(const std::map<Key, double>& m) {
  std::map<Key, float> out;
  for (const auto& [k, v] : m) out[k] = float(v);
  return out;
}

// Both files of `folder` hold exactly `want`: every record whole with both CRCs right, decoded
// with protobuf, no (tag, step) twice, no torn tail.
void check_folder_holds(const fs::path& folder, const std::map<Key, double>& want) {
  const Frames f = read_frames(the_event_file(folder));
  CHECK(f.length_crc_failures == 0);
  CHECK(f.data_crc_failures == 0);
  CHECK(!f.cut_short);
  CHECK(f.whole_bytes == f.file_bytes);
  const Decoded d = decode_all(f);
  CHECK_MESSAGE(d.duplicates == 0, "first duplicate: " << d.first_duplicate);
  const std::string diff = differences(d.values, as_float(want));
  CHECK_MESSAGE(diff.empty(), diff);
  const JsonLines j = read_jsonl(folder / "metrics.jsonl");
  CHECK(j.duplicates == 0);
  CHECK(!j.last_line_cut);
  const std::string jdiff = differences(j.values, want);
  CHECK_MESSAGE(jdiff.empty(), jdiff);
}

int wait_child(pid_t pid) {
  int status = 0;
  REQUIRE(::waitpid(pid, &status, 0) == pid);
  return status;
}

}  // namespace

TEST_CASE("CRC-32C: the check values of RFC 3720 and the bitwise definition") {
  using metrics::crc32c;
  CHECK(crc32c("123456789") == 0xE3069283u);
  const std::string zeros(32, '\0'), ones(32, '\xFF');
  std::string ascending;
  for (int i = 0; i < 32; ++i) ascending.push_back(char(i));
  CHECK(crc32c(zeros) == 0x8A9136AAu);
  CHECK(crc32c(ones) == 0x62A8AB43u);
  CHECK(crc32c(ascending) == 0x46DD794Eu);
  CHECK(crc32c("") == 0u);
  // in pieces, and against this file's bitwise version on every length up to 300
  std::string text;
  for (int i = 0; i < 300; ++i) text.push_back(char((i * 131 + 7) & 0xFF));
  CHECK(crc32c(text.data() + 100, 200, crc32c(text.data(), 100)) == crc32c(text));
  for (std::size_t n = 0; n <= text.size(); ++n) {
    const auto* p = reinterpret_cast<const unsigned char*>(text.data());
    REQUIRE(crc32c(text.data(), n) == bitwise_crc32c(p, n));
    REQUIRE(metrics::masked_crc32c(text.data(), n) == masked(p, n));
  }
}

TEST_CASE("tag scheme: metric names, sources, run folders") {
  using metrics::point_tag;
  CHECK(point_tag("socket_insertion", "eval", "eval") == "socket_insertion/eval_success");
  CHECK(point_tag("socket_insertion", "train", "eval") == "");  // a training point's last evaluation is stale
  CHECK(point_tag("socket_insertion", "train", "critic") == "socket_insertion/critic_loss");
  CHECK(point_tag("socket_insertion", "train", "y-entropy") == "socket_insertion/td_target_entropy");
  CHECK(point_tag("socket_insertion", "train", "train-success(20)") == "socket_insertion/train_success_20");
  CHECK(point_tag("bc socket_insertion", "gradient", "loss") == "bc_socket_insertion/loss");
  CHECK(point_tag("a", "train", "new metric!") == "a/new_metric_");
  CHECK(metrics::run_folder("tb", "my label/x", 3) == fs::path("tb") / "my_label_x-s3");
}

TEST_CASE("event file: every record's CRCs hold and every Event decodes to the run's tags, steps and values") {
  TempDir dir("metrics-write");
  const fs::path folder = dir / "cider-s1";
  const ScriptedRun run;
  {
    metrics::MetricsSink sink(folder);
    sink.run_started(0);
    sink.note("", "=== stage 1/3: reach_0 ===");  // notes are text: nothing written
    run.play(sink, 0, run.stages);
  }
  const fs::path events = the_event_file(folder);
  const std::string name = events.filename().string();
  CHECK(name.rfind("events.out.tfevents.", 0) == 0);
  CHECK(name.size() > std::string("events.out.tfevents.").size() + 2);
  check_folder_holds(folder, expected_values(run, run.stages));

  // The same through the library's scan and decode.
  const metrics::RecordScan scan = metrics::scan_record_file(events);
  CHECK(scan.stop_reason.empty());
  CHECK(scan.valid_bytes == scan.file_bytes);
  CHECK(metrics::decode_event(scan.records.front()).file_version == "brain.Event:2");
  // one event per point that wrote something and one per stage end
  const Decoded d = decode_all(read_frames(events));
  CHECK(d.events == int(scan.records.size()) - 1);
  // A tag's steps increase within a stage (an evaluation at a training point's step adds only eval_success).
  std::map<std::string, long long> last;
  for (const auto& [step, tag] : d.steps_in_order) {
    if (last.count(tag)) CHECK_MESSAGE(step > last[tag], tag);
    last[tag] = step;
  }
  CHECK(d.values.at({"reach_0/eval_success", 0}) == float(0.1 * 0.5));
  CHECK(d.values.at({"success/reach_0", 3}) == 0.75f);
  CHECK(d.values.at({"drift/reach_1", 3}) == float(0.01 * 4));
  CHECK(!d.values.count({"drift/reach_0", 1}));  // the first stage has no earlier task
  CHECK(!d.values.count({"reach_0/distill_loss", 100}));
  // the JSON lines carry the 1-based stage
  const JsonLines j = read_jsonl(folder / "metrics.jsonl");
  CHECK(j.stage.at({"reach_2/critic_loss", 100}) == 3);
  CHECK(j.stage.at({"success/reach_0", 1}) == 1);

  // A change the test must see: a flipped byte in any record breaks one of its CRCs.
  std::string bytes = slurp(events);
  bytes[bytes.size() / 2] ^= 0x20;
  std::ofstream(dir / "flipped", std::ios::binary) << bytes;
  const Frames flipped = read_frames(dir / "flipped");
  CHECK(flipped.length_crc_failures + flipped.data_crc_failures == 1);
  CHECK(!metrics::scan_record_file(dir / "flipped").stop_reason.empty());
}

TEST_CASE("a writer killed mid-run leaves files readable up to its last flushed record, and the resumed writer repeats no step") {
  TempDir dir("metrics-kill");
  const ScriptedRun run;
  const fs::path folder = dir / "cider-s1";
  // The child: stage 1 whole, 5 points of stage 2, half a record more (a kill inside a write), SIGKILL.
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    try {
      metrics::MetricsSink sink(folder);
      sink.run_started(0);
      run.play(sink, 0, 2, 5);
      std::string framed;
      metrics::append_record(framed, metrics::encode_event(metrics::Event{1.7e9, 999, "", {{"torn/tag", 1.0f}}}));
      std::ofstream(sink.event_file(), std::ios::binary | std::ios::app) << framed.substr(0, framed.size() - 5);
      std::ofstream(sink.jsonl_file(), std::ios::binary | std::ios::app) << R"({"stage": 2, "step": 999, "ta)";
    } catch (...) {
      ::_exit(3);
    }
    ::kill(::getpid(), SIGKILL);
    ::_exit(4);
  }
  const int status = wait_child(child);
  REQUIRE(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGKILL);

  // Readable up to the last flushed record: every whole record's CRCs hold, the tail is cut short.
  const Frames f = read_frames(the_event_file(folder));
  CHECK(f.length_crc_failures == 0);
  CHECK(f.data_crc_failures == 0);
  CHECK(f.cut_short);
  const Decoded d = decode_all(f);
  CHECK(d.duplicates == 0);
  const std::map<Key, double> before_kill = expected_values(run, 1, 5);
  const std::string diff = differences(d.values, as_float(before_kill));
  CHECK_MESSAGE(diff.empty(), diff);
  CHECK(metrics::scan_record_file(the_event_file(folder)).stop_reason.find("cut short") != std::string::npos);
  const JsonLines j = read_jsonl(folder / "metrics.jsonl");
  CHECK(j.last_line_cut);
  CHECK(differences(j.values, before_kill).empty());

  SUBCASE("resumed after the last finished stage") {
    metrics::MetricsSink sink(folder);
    sink.run_started(1);  // the loop restored stage 1: stage 2 is rerun from its start
    run.play(sink, 1, run.stages);
  }
  SUBCASE("resumed after a stage whose end was written but whose checkpoint was not") {
    {
      metrics::MetricsSink sink(folder);
      sink.run_started(1);
      run.play(sink, 1, 2);  // stage 2 ends (its marker is written) ...
    }                        // ... and the process dies before the loop saves its progress
    metrics::MetricsSink sink(folder);
    sink.run_started(1);
    run.play(sink, 1, run.stages);
  }
  check_folder_holds(folder, expected_values(run, run.stages));

  // A run that starts over (no finished stage) starts the files over, in the same event file.
  const fs::path events = the_event_file(folder);
  {
    metrics::MetricsSink sink(folder);
    sink.run_started(0);
    run.play(sink, 0, 1, 2);
  }
  CHECK(the_event_file(folder) == events);
  check_folder_holds(folder, expected_values(run, 0, 2));
}

TEST_CASE("killed at random moments, resumed each time: whole records before the kill, one copy of every step at the end") {
  TempDir dir("metrics-random-kill");
  ScriptedRun run;
  run.stages = 4;
  run.points = 300;
  const std::map<Key, double> want = expected_values(run, run.stages);
  std::mt19937 rng(7);
  int killed_mid_run = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const fs::path folder = dir / ("run-" + std::to_string(trial));
    std::size_t completed = 0;
    for (int attempt = 0; attempt < 20; ++attempt) {
      const pid_t child = ::fork();
      REQUIRE(child >= 0);
      if (child == 0) {
        try {
          metrics::MetricsSink sink(folder);
          sink.run_started(completed);
          run.play(sink, completed, run.stages);
        } catch (...) {
          ::_exit(3);
        }
        ::_exit(0);
      }
      if (attempt < 15) {  // then let it finish
        std::this_thread::sleep_for(std::chrono::microseconds(std::uniform_int_distribution<int>(0, 40000)(rng)));
        ::kill(child, SIGKILL);
      }
      const int status = wait_child(child);
      if (WIFEXITED(status)) {
        REQUIRE(WEXITSTATUS(status) == 0);
        break;
      }
      ++killed_mid_run;
      // Whatever the moment: whole records with right CRCs, at most a record cut short at the end.
      bool has_file = false;
      if (fs::exists(folder))
        for (const auto& e : fs::directory_iterator(folder)) has_file = has_file || e.path().filename().string().rfind("events.out.tfevents.", 0) == 0;
      if (!has_file) continue;  // killed before the sink created its file
      const Frames f = read_frames(the_event_file(folder));
      REQUIRE(f.length_crc_failures == 0);
      REQUIRE(f.data_crc_failures == 0);
      if (f.payloads.empty()) continue;  // killed before the file's first record was whole
      const Decoded d = decode_all(f);
      REQUIRE(d.duplicates == 0);
      for (const auto& [key, value] : d.values) REQUIRE_MESSAGE(want.count(key), key.first << " @ " << key.second);
      // The loop would resume after the stages its checkpoint holds: those whose end the sink
      // wrote to both files (the loop saves its checkpoint after stage() returns), or one fewer
      // (killed between the stage's end and its checkpoint).
      const JsonLines j = read_jsonl(folder / "metrics.jsonl");
      REQUIRE(j.duplicates == 0);
      std::size_t ended = 0;
      while (d.values.count({"stage/completed", (long long)ended + 1}) && j.values.count({"stage/completed", (long long)ended + 1})) ++ended;
      completed = (ended > 0 && attempt % 2 == 1) ? ended - 1 : ended;
    }
    check_folder_holds(folder, want);
  }
  MESSAGE(killed_mid_run << " kills mid-run");
  CHECK(killed_mid_run > 0);
}

TEST_CASE("a folder with two event files is refused, and a run never told where it starts begins afresh") {
  TempDir dir("metrics-refuse");
  const fs::path folder = dir / "x-s1";
  fs::create_directories(folder);
  std::ofstream(folder / "events.out.tfevents.1.a") << "";
  std::ofstream(folder / "events.out.tfevents.2.b") << "";
  metrics::MetricsSink sink(folder);
  const std::string message = test::error_of<std::runtime_error>([&] { sink.run_started(0); });
  CHECK(test::contains(message, "holds 2 event files"));

  const fs::path fresh = dir / "y-s1";
  const ScriptedRun run;
  {
    metrics::MetricsSink s(fresh);
    run.play(s, 0, 1);  // no run_started: as run_started(0)
  }
  check_folder_holds(fresh, expected_values(run, 1));
}
