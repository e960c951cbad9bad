#include "cider_metrics/metrics_sink.hpp"

#include "cider_metrics/event_file.hpp"

#include "cider/detail/fs.hpp"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <stdexcept>

namespace cider::metrics {

namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string host_name() {
  char buf[256] = {};
  if (::gethostname(buf, sizeof buf - 1) != 0 || buf[0] == 0) return "localhost";
  return tag_part(buf);
}

// "a/b c" -> "a/b_c": tag_part of every '/'-separated part.
std::string tag_path(const std::string& name) {
  std::string out;
  std::size_t from = 0;
  for (;;) {
    const std::size_t slash = name.find('/', from);
    out += tag_part(name.substr(from, slash == std::string::npos ? std::string::npos : slash - from));
    if (slash == std::string::npos) return out;
    out += '/';
    from = slash + 1;
  }
}

constexpr const char* kStageMarker = "stage/completed";

// Where a file is cut on a resume after `completed` stages: just past the last record or line
// that holds the marker of a stage <= completed, before the first marker of a later stage.
struct Cut {
  std::uint64_t keep = 0;
  void marker(double stage, std::uint64_t end, std::size_t completed, bool& stop) {
    if (stage <= double(completed) + 0.5) keep = end;
    else stop = true;
  }
};

// The event file's cut: the header (the first record, the file version) is kept when it is whole.
std::uint64_t event_file_cut(const std::filesystem::path& file, std::size_t completed) {
  const RecordScan scan = scan_record_file(file);
  if (scan.records.empty()) return 0;
  Cut cut;
  try {
    if (decode_event(scan.records[0]).file_version.empty()) return 0;
  } catch (const std::runtime_error&) {
    return 0;
  }
  cut.keep = scan.record_end[0];
  if (completed == 0) return cut.keep;
  bool stop = false;
  for (std::size_t i = 1; i < scan.records.size() && !stop; ++i) {
    Event e;
    try {
      e = decode_event(scan.records[i]);
    } catch (const std::runtime_error&) {
      break;  // whole by its CRCs but not ours: keep what came before
    }
    for (const ScalarValue& v : e.values)
      if (v.tag == kStageMarker) cut.marker(double(v.value), scan.record_end[i], completed, stop);
  }
  return cut.keep;
}

std::uint64_t jsonl_cut(const std::filesystem::path& file, std::size_t completed) {
  if (completed == 0) return 0;
  const std::vector<char> bytes = cider::detail::read_binary_file(file);
  Cut cut;
  bool stop = false;
  std::size_t at = 0;
  while (!stop) {
    const auto newline = std::find(bytes.begin() + std::ptrdiff_t(at), bytes.end(), '\n');
    if (newline == bytes.end()) break;  // a line cut short by a kill
    const std::size_t end = std::size_t(newline - bytes.begin()) + 1;
    const nlohmann::json line = nlohmann::json::parse(bytes.begin() + std::ptrdiff_t(at), newline, nullptr, false);
    if (line.is_discarded() || !line.is_object()) break;
    if (line.value("tag", "") == kStageMarker && line.contains("value") && line["value"].is_number())
      cut.marker(line["value"].get<double>(), end, completed, stop);
    at = end;
  }
  return cut.keep;
}

}  // namespace

std::string tag_part(const std::string& s) {
  if (s.empty()) return "_";
  std::string out = s;
  for (char& c : out) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-';
    if (!ok) c = '_';
  }
  return out;
}

std::string point_tag(const std::string& source, const std::string& phase, const std::string& metric) {
  static const std::map<std::string, std::string> names = {
      {"ep", "episodes"},          {"train-success(20)", "train_success_20"},
      {"eval", "eval_success"},    {"Q", "q_mean"},
      {"critic", "critic_loss"},   {"actor", "actor_loss"},
      {"alpha", "temperature"},    {"H", "entropy"},
      {"y", "td_target"},          {"y-entropy", "td_target_entropy"},
      {"distill", "distill_loss"}, {"interventions", "interventions"},
      {"loss", "loss"}};
  // A training point repeats the last evaluation's value, written already at its own step.
  if (metric == "eval" && phase != "eval") return "";
  const auto it = names.find(metric);
  return tag_part(source) + "/" + (it != names.end() ? it->second : tag_part(metric));
}

std::filesystem::path run_folder(const std::filesystem::path& dir, const std::string& name, std::uint64_t seed) {
  return dir / (tag_part(name) + "-s" + std::to_string(seed));
}

MetricsSink::MetricsSink(std::filesystem::path folder) : folder_(std::move(folder)) {}
MetricsSink::~MetricsSink() = default;

std::filesystem::path MetricsSink::event_file() const { return events_ ? events_->path() : std::filesystem::path(); }

void MetricsSink::open(std::size_t completed) {
  std::filesystem::create_directories(folder_);
  std::vector<std::filesystem::path> event_files;
  for (const auto& entry : std::filesystem::directory_iterator(folder_)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(kEventFilePrefix, 0) == 0) event_files.push_back(entry.path());
  }
  if (event_files.size() > 1)
    throw std::runtime_error("metrics folder " + folder_.string() + " holds " + std::to_string(event_files.size()) +
                             " event files; the metrics sink writes one per run folder: remove the others or use another folder");
  std::filesystem::path event_path;
  std::uint64_t keep = 0;
  if (event_files.empty()) {
    event_path = folder_ / (std::string(kEventFilePrefix) + std::to_string(std::time(nullptr)) + "." + host_name());
  } else {
    event_path = event_files[0];
    keep = event_file_cut(event_path, completed);
  }
  events_ = std::make_unique<AppendFile>(event_path, keep);
  if (keep == 0) {
    Event header;
    header.wall_time = now_seconds();
    header.file_version = kFileVersion;
    std::string framed;
    append_record(framed, encode_event(header));
    events_->append(framed);
    events_->sync();
  }
  const std::filesystem::path jsonl = jsonl_file();
  jsonl_ = std::make_unique<AppendFile>(jsonl, std::filesystem::exists(jsonl) ? jsonl_cut(jsonl, completed) : 0);
  stage_ = completed;
  last_step_.clear();
}

void MetricsSink::write(std::int64_t step, std::size_t stage_number, const std::vector<ProgressMetric>& values, bool sync) {
  const double wall = now_seconds();
  Event e;
  e.wall_time = wall;
  e.step = step;
  std::string lines;
  for (const ProgressMetric& v : values) {
    e.values.push_back({v.name, float(v.value)});
    nlohmann::json line = {{"stage", stage_number}, {"step", step}, {"tag", v.name}, {"wall_time", wall}};
    line["value"] = std::isfinite(v.value) ? nlohmann::json(v.value) : nlohmann::json(nullptr);
    lines += line.dump() + "\n";
  }
  std::string framed;
  append_record(framed, encode_event(e));
  events_->append(framed);
  jsonl_->append(lines);
  if (sync) {
    events_->sync();
    jsonl_->sync();
  } else {
    events_->flush();
    jsonl_->flush();
  }
}

void MetricsSink::run_started(std::size_t completed_stages) {
  const std::lock_guard<std::mutex> lock(mutex_);
  open(completed_stages);
}

void MetricsSink::point(const ProgressPoint& p) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (!events_) open(0);
  std::vector<ProgressMetric> values;
  auto add = [&](const std::string& tag, double value) {
    if (tag.empty()) return;
    const auto it = last_step_.find(tag);
    if (it != last_step_.end() && p.step <= it->second) return;
    last_step_[tag] = p.step;
    values.push_back({tag, value});
  };
  for (const ProgressMetric& m : p.metrics) add(point_tag(p.source, p.phase, m.name), m.value);
  add(tag_part(p.source) + "/wall_seconds", p.elapsed_seconds);
  if (!values.empty()) write(p.step, stage_ + 1, values, false);
}

void MetricsSink::note(const std::string&, const std::string&) {}

void MetricsSink::stage(const ProgressStage& s) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (!events_) open(s.stage);
  std::vector<ProgressMetric> values;
  double sum = 0;
  for (const ProgressMetric& m : s.success) {
    values.push_back({"success/" + tag_part(m.name), m.value});
    sum += m.value;
  }
  if (!s.success.empty()) values.push_back({"success/average", sum / double(s.success.size())});
  for (const ProgressMetric& m : s.drift) values.push_back({"drift/" + tag_part(m.name), m.value});
  for (const ProgressMetric& m : s.metrics) values.push_back({"stage/" + tag_path(m.name), m.value});
  values.push_back({"stage/wall_seconds", s.wall_seconds});
  values.push_back({"run/wall_seconds", s.run_wall_seconds});
  values.push_back({kStageMarker, double(s.stage + 1)});
  write(std::int64_t(s.stage + 1), s.stage + 1, values, true);
  stage_ = s.stage + 1;
  last_step_.clear();
}

}  // namespace cider::metrics
