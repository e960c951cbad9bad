#pragma once
// Where a training loop's progress goes. The loops (OnlineTrainer, InteractiveDistillation, the
// offline baselines) report values, not text: periodic points with named metrics, and one-line
// notes (a stage begins or ends, a run resumes). A ProgressSink decides what to do with them:
// print them, plot them, send them to a lab's dashboard. Loops take a ProgressSink* and stay
// silent without one (the default); StreamProgress prints the lines cider_continual shows.

#include <cmath>
#include <cstdio>
#include <ostream>
#include <string>
#include <vector>

namespace cider {

struct ProgressMetric {
  std::string name;
  double value;
};

// One periodic report: `source` is what is being trained (the task, or "<method> <task>"),
// `phase` what the point marks ("train", "eval", or "loss" for an offline loss curve).
struct ProgressPoint {
  std::string source;
  std::string phase;
  long long step = 0;
  long long budget = 0;
  std::vector<ProgressMetric> metrics;  // in display order
  double elapsed_seconds = 0;
  double remaining_seconds = 0;  // an estimate; 0 when unknown
};

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void point(const ProgressPoint& p) = 0;
  virtual void note(const std::string& source, const std::string& text) = 0;
};

// Prints every point as one line:
//   [source] phase step 300/1000 | name value name value ... | 12.3 s, <= 28.7 s left
// and every note as "[source] text" (or the text alone when the source is empty).
class StreamProgress : public ProgressSink {
 public:
  explicit StreamProgress(std::ostream& out) : out_(&out) {}

  void point(const ProgressPoint& p) override {
    std::string line = "[" + p.source + "] " + p.phase + " step " + std::to_string(p.step) + "/" + std::to_string(p.budget) + " |";
    for (const ProgressMetric& m : p.metrics) line += " " + m.name + " " + format(m.value);
    line += " | " + fixed1(p.elapsed_seconds) + " s";
    if (p.remaining_seconds > 0) line += ", <= " + fixed1(p.remaining_seconds) + " s left";
    *out_ << line << "\n" << std::flush;
  }
  void note(const std::string& source, const std::string& text) override {
    *out_ << (source.empty() ? "" : "[" + source + "] ") << text << "\n" << std::flush;
  }

  // Integers as integers, the rest with four significant digits.
  static std::string format(double v) {
    char buf[32];
    if (std::isfinite(v) && v == std::round(v) && std::fabs(v) < 1e15) std::snprintf(buf, sizeof buf, "%.0f", v);
    else std::snprintf(buf, sizeof buf, "%.4g", v);
    return buf;
  }

 private:
  static std::string fixed1(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", v);
    return buf;
  }
  std::ostream* out_;
};

}  // namespace cider
