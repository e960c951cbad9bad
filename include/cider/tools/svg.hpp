#pragma once
// Dependency-free SVG figures for evaluation reports: the success-matrix heatmap, line charts
// (stage average A_k per method, learning curves), a grouped bar chart with error bars, and a
// helper to set figures side by side. Success values are rates in [0, 1] and are drawn as
// percentages. Colours: Okabe-Ito for series, viridis for the heatmap (both colour-blind safe).
// Every function returns a complete SVG document; write_svg_file stores one atomically.

#include "cider/detail/fs.hpp"
#include "cider/eval/metrics.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace cider::svg {

// Okabe & Ito's colour-blind-safe palette, ordered for contrast on white (yellow last), then four
// of Paul Tol's muted colours, so that up to twelve series (the protocol's nine methods) differ.
inline const std::vector<std::string>& palette() {
  static const std::vector<std::string> colours = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
                                                   "#000000", "#F0E442", "#882255", "#999933", "#44AA99", "#777777"};
  return colours;
}

// `text` made safe as XML character data or attribute value: & < > " ' escaped, control
// characters XML forbids dropped, invalid UTF-8 bytes replaced by U+FFFD.
inline std::string escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) {
      switch (c) {
        case '&': out += "&amp;"; break;
        case '<': out += "&lt;"; break;
        case '>': out += "&gt;"; break;
        case '"': out += "&quot;"; break;
        case '\'': out += "&apos;"; break;
        default:
          if (c >= 0x20 || c == '\t' || c == '\n' || c == '\r') out += char(c);
      }
      ++i;
      continue;
    }
    const std::size_t len = c >= 0xF0 && c <= 0xF4 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 && c <= 0xDF ? 2 : 0;
    bool ok = len > 0 && i + len <= text.size();
    for (std::size_t j = 1; ok && j < len; ++j) ok = (static_cast<unsigned char>(text[i + j]) & 0xC0) == 0x80;
    if (ok && len == 3) {  // no overlong forms or surrogates
      const unsigned char c1 = static_cast<unsigned char>(text[i + 1]);
      ok = !(c == 0xE0 && c1 < 0xA0) && !(c == 0xED && c1 >= 0xA0);
    }
    if (ok && len == 4) {
      const unsigned char c1 = static_cast<unsigned char>(text[i + 1]);
      ok = !(c == 0xF0 && c1 < 0x90) && !(c == 0xF4 && c1 >= 0x90);
    }
    if (ok) {
      out.append(text.substr(i, len));
      i += len;
    } else {
      out += "\xEF\xBF\xBD";
      ++i;
    }
  }
  return out;
}

// Viridis colour ("#rrggbb") of v in [0, 1] (clamped).
inline std::string viridis(double v) {
  static const unsigned char stops[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},  {44, 113, 142}, {33, 144, 141},
                                            {39, 173, 129}, {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  v = std::isnan(v) ? 0.0 : std::clamp(v, 0.0, 1.0);
  const double pos = v * 8;
  const int lo = std::min(int(pos), 7);
  const double f = pos - lo;
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", int(std::lround(stops[lo][0] + f * (stops[lo + 1][0] - stops[lo][0]))),
                int(std::lround(stops[lo][1] + f * (stops[lo + 1][1] - stops[lo][1]))),
                int(std::lround(stops[lo][2] + f * (stops[lo + 1][2] - stops[lo][2]))));
  return buf;
}

// Success rate as a percentage label: "93%" for whole percentages, else one decimal ("55.8%").
inline std::string percent_label(double rate) {
  const double p = rate * 100;
  char buf[32];
  const bool whole = std::fabs(p - std::round(p)) < 0.05;
  const auto r = std::to_chars(buf, buf + sizeof buf, whole ? std::round(p) : p, std::chars_format::fixed, whole ? 0 : 1);
  return std::string(buf, r.ptr) + "%";
}

// A line: y values are success rates (NaN leaves a gap); y_std (empty or one per point) draws a
// shaded band of ± std. colour: a palette index (-1: the series' position); dashed for references.
struct Series {
  std::string name;
  std::vector<double> x, y, y_std;
  int colour = -1;
  bool dashed = false;
  double ring_x = std::numeric_limits<double>::quiet_NaN();  // the point at this x is ringed (NaN: none)
};

struct ChartOptions {
  std::string title, x_label, y_label = "Success rate";
  double width = 680, height = 420;  // minimum size; grows to fit the legend
  bool integer_x = false;            // ticks at the integer x values only (e.g. stages 1..T)
  bool legend_below = false;         // legend in rows under the plot instead of at the right
  double y_max = 1;                  // the y axis runs from 0 to y_max ...
  bool y_percent = true;             // ... labelled in percent of 1, or with the values themselves
};

// Bars of one series (e.g. a method) over the chart's groups (e.g. tasks): mean and std rates.
struct BarSeries {
  std::string name;
  std::vector<double> mean, std;  // std empty = no error bars
};

struct HeatmapOptions {
  std::string title = "Success matrix";
  bool show_std = true;            // "± std over evaluation sets" under each value when any std > 0
  bool show_stage_average = true;  // an A_k column next to the matrix
};

namespace detail {

inline std::string num(double v) {
  char buf[48];
  if (!std::isfinite(v)) v = 0;
  auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, 2);
  std::string s(buf, r.ptr);
  while (s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  return s == "-0" ? "0" : s;
}

inline std::string fixed1(double v) {
  char buf[48];
  const auto r = std::to_chars(buf, buf + sizeof buf, std::isfinite(v) ? v : 0.0, std::chars_format::fixed, 1);
  return std::string(buf, r.ptr);
}

inline std::size_t utf8_length(std::string_view s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}

// Approximate rendered width of text in a sans-serif font (no font metrics available).
inline double text_width(std::string_view s, double size) { return 0.6 * size * double(utf8_length(s)); }

// Greedy word wrap into lines of at most `max_chars` characters (longer words are cut, after
// their last '_' or '-' that fits if they have one), at most `max_lines` lines, the last one cut
// with an ellipsis when the text does not fit.
inline std::vector<std::string> wrap(const std::string& text, std::size_t max_chars, std::size_t max_lines = 3) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  std::vector<std::string> words;
  for (std::string word; in >> word;) {
    // Words longer than a line are cut into pieces of max_chars characters.
    while (utf8_length(word) > max_chars) {
      std::size_t cut = 0;
      for (std::size_t n = 0; n < max_chars; ++n)
        do ++cut;
        while (cut < word.size() && (static_cast<unsigned char>(word[cut]) & 0xC0) == 0x80);
      const std::size_t joint = word.find_last_of("_-", cut - 1);
      if (joint != std::string::npos && joint > 0) cut = joint + 1;
      words.push_back(word.substr(0, cut));
      word.erase(0, cut);
    }
    words.push_back(word);
  }
  std::string line;
  for (const std::string& word : words) {
    if (!line.empty() && utf8_length(line) + 1 + utf8_length(word) > max_chars) {
      lines.push_back(line);
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) lines.push_back(line);
  if (lines.size() > max_lines) {
    lines.resize(max_lines);
    lines.back() += "\xE2\x80\xA6";
  }
  return lines;
}

inline constexpr const char* kFont = "DejaVu Sans, Helvetica, Arial, sans-serif";

// Accumulates SVG elements; document() wraps them in the root element.
class Canvas {
 public:
  Canvas(double width, double height) : width_(width), height_(height) {}
  double width() const { return width_; }
  double height() const { return height_; }

  void raw(const std::string& s) { body_ << s << '\n'; }
  void rect(double x, double y, double w, double h, const std::string& fill, const std::string& extra = "") {
    body_ << "<rect x=\"" << num(x) << "\" y=\"" << num(y) << "\" width=\"" << num(w) << "\" height=\"" << num(h)
          << "\" fill=\"" << fill << "\"" << (extra.empty() ? "" : " " + extra) << "/>\n";
  }
  void line(double x1, double y1, double x2, double y2, const std::string& stroke, double width = 1, const std::string& extra = "") {
    body_ << "<line x1=\"" << num(x1) << "\" y1=\"" << num(y1) << "\" x2=\"" << num(x2) << "\" y2=\"" << num(y2)
          << "\" stroke=\"" << stroke << "\" stroke-width=\"" << num(width) << "\"" << (extra.empty() ? "" : " " + extra) << "/>\n";
  }
  void polygon(const std::vector<std::pair<double, double>>& points, const std::string& fill, const std::string& extra = "") {
    body_ << "<polygon points=\"";
    for (const auto& [x, y] : points) body_ << num(x) << ',' << num(y) << ' ';
    body_ << "\" fill=\"" << fill << "\"" << (extra.empty() ? "" : " " + extra) << "/>\n";
  }
  // Text at (x, y) (baseline); anchor: start | middle | end; rotate in degrees about (x, y).
  void text(double x, double y, const std::string& s, double size, const std::string& anchor = "start",
            const std::string& extra = "", double rotate = 0) {
    body_ << "<text x=\"" << num(x) << "\" y=\"" << num(y) << "\" font-size=\"" << num(size) << "\" text-anchor=\"" << anchor << "\"";
    if (rotate != 0) body_ << " transform=\"rotate(" << num(rotate) << ' ' << num(x) << ' ' << num(y) << ")\"";
    body_ << (extra.empty() ? "" : " " + extra) << ">" << escape(s) << "</text>\n";
  }
  // Lines of text centred on x, the first baseline at y.
  void text_lines(double x, double y, const std::vector<std::string>& lines, double size, const std::string& extra = "") {
    for (std::size_t i = 0; i < lines.size(); ++i) text(x, y + double(i) * size * 1.2, lines[i], size, "middle", extra);
  }
  void title(const std::string& s) {
    if (!s.empty()) text(width_ / 2, 26, s, 16, "middle", "font-weight=\"bold\"");
  }

  std::string document() const {
    std::ostringstream out;
    out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << num(width_) << "\" height=\"" << num(height_)
        << "\" viewBox=\"0 0 " << num(width_) << ' ' << num(height_) << "\" font-family=\"" << kFont << "\">\n"
        << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
        << body_.str() << "</svg>\n";
    return out.str();
  }

 private:
  double width_, height_;
  std::ostringstream body_;
};

}  // namespace detail

// A blank SVG document to draw on (rect, line, polygon, text; text is escaped), for figures of
// your own in the same style.
using Canvas = detail::Canvas;

namespace detail {

// About `target` "nice" ticks (1, 2, 2.5 or 5 x 10^n apart) covering [lo, hi].
inline std::vector<double> nice_ticks(double lo, double hi, int target = 6) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> ticks;
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + step * 1e-9; t += step) ticks.push_back(std::fabs(t) < step * 1e-9 ? 0 : t);
  return ticks;
}

// Tick label with an SI suffix: 1500 -> "1.5k", 2000000 -> "2M".
inline std::string si_label(double v) {
  const char* suffix = "";
  double a = std::fabs(v);
  if (a >= 1e9) { v /= 1e9; suffix = "G"; }
  else if (a >= 1e6) { v /= 1e6; suffix = "M"; }
  else if (a >= 1e3) { v /= 1e3; suffix = "k"; }
  return num(v) + suffix;
}

inline double max_text_width(const std::vector<std::string>& texts, double size) {
  double w = 0;
  for (const std::string& t : texts) w = std::max(w, text_width(t, size));
  return w;
}

inline const std::string& colour_of(int index) { return palette()[std::size_t(index) % palette().size()]; }

struct LegendEntry {
  std::string name;
  int colour = 0;
  bool dashed = false;
  int marker = -1;  // marker shape, -1 = none
};

inline std::string marker(std::size_t index, double x, double y, const std::string& colour);

// Legend entries stacked at (x, y): a swatch (line, optionally dashed and with a marker, or a
// box) and the name.
inline void legend(Canvas& c, double x, double y, const std::vector<LegendEntry>& entries, bool boxes) {
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const LegendEntry& e = entries[i];
    const double yy = y + double(i) * 20;
    if (boxes) {
      c.rect(x, yy - 6, 14, 12, colour_of(e.colour));
    } else {
      c.line(x, yy, x + 22, yy, colour_of(e.colour), 2.5, e.dashed ? "stroke-dasharray=\"5,3\"" : "");
      if (e.marker >= 0) c.raw(marker(std::size_t(e.marker), x + 11, yy, colour_of(e.colour)));
    }
    c.text(x + 28, yy + 4.5, e.name, 12);
  }
}

inline double entry_width(const LegendEntry& e) { return 28 + text_width(e.name, 12) + 18; }

// Number of rows the entries take when laid out left to right within `width`.
inline int legend_rows(const std::vector<LegendEntry>& entries, double width) {
  int rows = entries.empty() ? 0 : 1;
  double x = 0;
  for (const LegendEntry& e : entries) {
    if (x > 0 && x + entry_width(e) > width) ++rows, x = 0;
    x += entry_width(e);
  }
  return rows;
}

// The entries left to right from (x, y), wrapping into rows of `width`.
inline void legend_in_rows(Canvas& c, double x, double y, double width, const std::vector<LegendEntry>& entries) {
  double dx = 0, dy = 0;
  for (const LegendEntry& e : entries) {
    if (dx > 0 && dx + entry_width(e) > width) dx = 0, dy += 20;
    legend(c, x + dx, y + dy, {e}, false);
    dx += entry_width(e);
  }
}

inline double legend_width(const std::vector<LegendEntry>& entries) {
  double w = 0;
  for (const LegendEntry& e : entries) w = std::max(w, text_width(e.name, 12));
  return entries.empty() ? 0 : 28 + w + 16;
}

// A marker of shape `index` (circle, square, triangle, diamond, ...) centred on (x, y).
inline std::string marker(std::size_t index, double x, double y, const std::string& colour) {
  const double r = 4;
  const std::string style = "fill=\"" + colour + "\" stroke=\"white\" stroke-width=\"1\"";
  switch (index % 4) {
    case 0: return "<circle cx=\"" + num(x) + "\" cy=\"" + num(y) + "\" r=\"" + num(r) + "\" " + style + "/>";
    case 1: return "<rect x=\"" + num(x - r) + "\" y=\"" + num(y - r) + "\" width=\"" + num(2 * r) + "\" height=\"" + num(2 * r) + "\" " + style + "/>";
    case 2:
      return "<polygon points=\"" + num(x) + "," + num(y - r * 1.2) + " " + num(x - r * 1.1) + "," + num(y + r * 0.8) + " " +
             num(x + r * 1.1) + "," + num(y + r * 0.8) + "\" " + style + "/>";
    default:
      return "<polygon points=\"" + num(x) + "," + num(y - r * 1.3) + " " + num(x + r * 1.3) + "," + num(y) + " " + num(x) + "," +
             num(y + r * 1.3) + " " + num(x - r * 1.3) + "," + num(y) + "\" " + style + "/>";
  }
}

// Plot area of a success chart; y(rate) is the canvas y of a rate (clamped to [0, 1]).
struct Frame {
  double left, top, width, height;
  double y_max = 1;  // the value at the top of the frame
  double y(double v) const { return top + height * (1 - std::clamp(v / y_max, 0.0, 1.0)); }
};

inline void draw_y_axis(Canvas& c, const Frame& f, const std::string& y_label, bool percent = true) {
  for (int p = 0; p <= 100; p += 20) {
    const double y = f.y(f.y_max * p / 100.0);
    c.line(f.left, y, f.left + f.width, y, p == 0 ? "#333333" : "#e0e0e0", 1);
    c.text(f.left - 8, y + 4, percent ? std::to_string(p) + "%" : num(f.y_max * p / 100.0), 12, "end");
  }
  c.line(f.left, f.top, f.left, f.top + f.height, "#333333", 1);
  c.text(18, f.top + f.height / 2, y_label, 13, "middle", "", -90);
}

inline void check_finite_or_nan(const std::vector<double>& v, const std::string& what) {
  for (std::size_t j = 0; j < v.size(); ++j)
    if (std::isinf(v[j])) throw std::invalid_argument(what + "[" + std::to_string(j) + "] is infinite");
}

}  // namespace detail

// Line chart of success rates against x (one line per series, with a legend at the right).
inline std::string line_chart(const std::vector<Series>& series, const ChartOptions& options) {
  using namespace detail;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  const bool markers = [&] {
    for (const Series& sr : series)
      if (sr.y.size() > 20) return false;
    return true;
  }();
  std::vector<LegendEntry> entries;
  for (std::size_t s = 0; s < series.size(); ++s) {
    const Series& sr = series[s];
    const std::string where = "line_chart: series[" + std::to_string(s) + "] (" + sr.name + ")";
    if (sr.x.size() != sr.y.size()) throw std::invalid_argument(where + ": x and y differ in length");
    if (!sr.y_std.empty() && sr.y_std.size() != sr.y.size()) throw std::invalid_argument(where + ": y_std and y differ in length");
    check_finite_or_nan(sr.y, where + ".y");
    for (std::size_t j = 0; j < sr.x.size(); ++j) {
      if (!std::isfinite(sr.x[j])) throw std::invalid_argument(where + ".x[" + std::to_string(j) + "] is not finite");
      x_lo = std::min(x_lo, sr.x[j]);
      x_hi = std::max(x_hi, sr.x[j]);
    }
    entries.push_back({sr.name, sr.colour >= 0 ? sr.colour : int(s), sr.dashed, markers ? int(s) : -1});
  }
  if (!(x_lo <= x_hi)) x_lo = 0, x_hi = 1;

  std::vector<double> ticks;
  if (options.integer_x) {
    const double step = std::max(1.0, std::ceil((x_hi - x_lo + 1) / 12));  // at most about 12 labels
    for (double t = std::ceil(x_lo); t <= x_hi; t += step) ticks.push_back(t);
    x_lo -= 0.3, x_hi += 0.3;
  } else {
    ticks = nice_ticks(x_lo == x_hi ? x_lo - 1 : x_lo, x_hi);
    x_lo = std::min(x_lo, ticks.front()), x_hi = std::max(x_hi, ticks.back());
  }
  if (x_hi == x_lo) x_hi = x_lo + 1;

  const double legend_w = options.legend_below ? 0 : legend_width(entries);
  const double width = std::max(options.width, 64 + 360 + 24 + legend_w);
  const double plot_w = width - 64 - 24 - legend_w;
  const double legend_h = options.legend_below ? legend_rows(entries, plot_w) * 20.0 + 6 : 0;
  const double height = std::max(options.height, 44 + 58 + legend_h + (options.legend_below ? 160 : double(entries.size()) * 20 + 16));
  Canvas c(width, height);
  c.title(options.title);
  const Frame f{64, 44, plot_w, height - 44 - 58 - legend_h, options.y_max};
  const auto X = [&](double x) { return f.left + f.width * (x - x_lo) / (x_hi - x_lo); };
  draw_y_axis(c, f, options.y_label, options.y_percent);
  for (double t : ticks) {
    c.line(X(t), f.top + f.height, X(t), f.top + f.height + 5, "#333333");
    c.text(X(t), f.top + f.height + 19, options.integer_x ? num(t) : si_label(t), 12, "middle");
  }
  c.text(f.left + f.width / 2, f.top + f.height + 44, options.x_label, 13, "middle");

  for (std::size_t s = 0; s < series.size(); ++s) {
    const Series& sr = series[s];
    const std::string& colour = colour_of(entries[s].colour);
    const std::string dash = sr.dashed ? " stroke-dasharray=\"6,4\"" : "";
    // Runs of consecutive finite points: a band, a polyline and markers for each.
    for (std::size_t b = 0; b < sr.y.size();) {
      if (std::isnan(sr.y[b])) { ++b; continue; }
      std::size_t e = b;
      while (e < sr.y.size() && !std::isnan(sr.y[e])) ++e;
      if (!sr.y_std.empty()) {
        std::string upper, lower;
        for (std::size_t j = b; j < e; ++j) {
          const double sd = std::isnan(sr.y_std[j]) ? 0 : sr.y_std[j];
          upper += num(X(sr.x[j])) + "," + num(f.y(sr.y[j] + sd)) + " ";
          lower = num(X(sr.x[j])) + "," + num(f.y(sr.y[j] - sd)) + " " + lower;
        }
        c.raw("<polygon points=\"" + upper + lower + "\" fill=\"" + colour + "\" fill-opacity=\"0.15\" stroke=\"none\"/>");
      }
      std::string points;
      for (std::size_t j = b; j < e; ++j) points += num(X(sr.x[j])) + "," + num(f.y(sr.y[j])) + " ";
      c.raw("<polyline points=\"" + points + "\" fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"2.2\"" + dash +
            " stroke-linejoin=\"round\"/>");
      if (markers)
        for (std::size_t j = b; j < e; ++j) c.raw(marker(s, X(sr.x[j]), f.y(sr.y[j]), colour));
      for (std::size_t j = b; j < e; ++j)
        if (sr.x[j] == sr.ring_x)
          c.raw("<circle cx=\"" + num(X(sr.x[j])) + "\" cy=\"" + num(f.y(sr.y[j])) + "\" r=\"7\" fill=\"none\" stroke=\"" + colour +
                "\" stroke-width=\"2\"/>");
      b = e;
    }
  }
  if (options.legend_below) legend_in_rows(c, f.left, f.top + f.height + 68, f.width, entries);
  else legend(c, f.left + f.width + 16, f.top + 8, entries, false);
  return c.document();
}

// The paper's Figure 3(a): stage average A_k (rates) against stage 1..T, one line per method.
// Series x may be left empty (then 1..n); y_std, if given, draws a ± std band.
inline std::string stage_average_chart(std::vector<Series> methods, const std::string& title = "Average success over seen tasks") {
  for (Series& m : methods)
    if (m.x.empty())
      for (std::size_t k = 0; k < m.y.size(); ++k) m.x.push_back(double(k + 1));
  ChartOptions o;
  o.title = title;
  o.x_label = "Stage k (tasks learned)";
  o.y_label = "Average success A_k";
  o.integer_x = true;
  return line_chart(methods, o);
}

// Learning curves: success rate against environment steps, several series with a legend.
inline std::string learning_curves_chart(const std::vector<Series>& curves, const std::string& title = "Learning curves",
                                         const std::string& x_label = "Environment steps") {
  ChartOptions o;
  o.title = title;
  o.x_label = x_label;
  return line_chart(curves, o);
}

// Grouped bars (groups along x, e.g. tasks; one bar per series, e.g. method) of mean success
// with ± std error bars, a legend at the right.
inline std::string grouped_bar_chart(const std::vector<std::string>& groups, const std::vector<BarSeries>& series, const ChartOptions& options) {
  using namespace detail;
  if (groups.empty()) throw std::invalid_argument("grouped_bar_chart: groups is empty");
  std::vector<LegendEntry> entries;
  for (std::size_t s = 0; s < series.size(); ++s) {
    const BarSeries& b = series[s];
    const std::string where = "grouped_bar_chart: series[" + std::to_string(s) + "] (" + b.name + ")";
    if (b.mean.size() != groups.size())
      throw std::invalid_argument(where + ": " + std::to_string(b.mean.size()) + " means for " + std::to_string(groups.size()) + " groups");
    if (!b.std.empty() && b.std.size() != groups.size()) throw std::invalid_argument(where + ": std and mean differ in length");
    check_finite_or_nan(b.mean, where + ".mean");
    entries.push_back({b.name, int(s), false, -1});
  }
  const double legend_w = legend_width(entries);
  const double min_group = std::max(60.0, 14.0 * double(series.size()) + 16);
  const double width = std::max(options.width, 64 + min_group * double(groups.size()) + 24 + legend_w);
  const double group_w = (width - 64 - 24 - legend_w) / double(groups.size());
  const std::size_t wrap_chars = std::max<std::size_t>(6, std::size_t(group_w / (0.6 * 11)));
  std::size_t label_lines = 1;
  std::vector<std::vector<std::string>> labels;
  for (const std::string& g : groups) {
    labels.push_back(wrap(g, wrap_chars));
    label_lines = std::max(label_lines, labels.back().size());
  }
  const double bottom = 30 + 13.2 * double(label_lines) + 8;
  Canvas c(width, options.height);
  c.title(options.title);
  const Frame f{64, 44, group_w * double(groups.size()), options.height - 44 - bottom};
  draw_y_axis(c, f, options.y_label);
  const double bar_w = series.empty() ? 0 : std::min(48.0, group_w * 0.8 / double(series.size()));
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const double gx = f.left + group_w * double(g);
    const double x0 = gx + (group_w - bar_w * double(series.size())) / 2;
    for (std::size_t s = 0; s < series.size(); ++s) {
      const double m = series[s].mean[g];
      if (std::isnan(m)) continue;
      const double x = x0 + bar_w * double(s);
      c.rect(x + 1, std::min(f.y(m), f.y(0) - 1.5), bar_w - 2, std::max(f.y(0) - f.y(m), 1.5), colour_of(int(s)));
      double top = f.y(m);
      if (!series[s].std.empty() && !std::isnan(series[s].std[g])) {
        const double sd = series[s].std[g];
        const double cx = x + bar_w / 2, y1 = f.y(m - sd), y2 = f.y(m + sd), cap = std::min(6.0, bar_w / 3);
        c.line(cx, y1, cx, y2, "#222222", 1.3);
        c.line(cx - cap, y1, cx + cap, y1, "#222222", 1.3);
        c.line(cx - cap, y2, cx + cap, y2, "#222222", 1.3);
        top = y2;
      }
      if (bar_w >= 30) c.text(x + bar_w / 2, top - 4, percent_label(m), 10, "middle");
    }
    c.text_lines(gx + group_w / 2, f.top + f.height + 17, labels[g], 11);
  }
  c.text(f.left + f.width / 2, options.height - 12, options.x_label, 13, "middle");
  legend(c, f.left + f.width + 16, f.top + 8, entries, true);
  return c.document();
}

// The success matrix as a heatmap in the layout of the paper's Figure 3(b): row k = the policy
// after stage k, column i = task i, the lower triangle i <= k filled (unmeasured cells empty),
// each cell coloured by its mean and labelled with it as a percentage (and ± std over evaluation
// sets); an A_k column at the right and a colour legend. task_names: one per task.
inline std::string success_matrix_heatmap(const SuccessMatrix& s, const std::vector<std::string>& task_names,
                                          const HeatmapOptions& options = {}) {
  using namespace detail;
  const int T = s.num_tasks();
  if (T == 0) throw std::invalid_argument("success_matrix_heatmap: the success matrix is empty");
  if (int(task_names.size()) != T)
    throw std::invalid_argument("success_matrix_heatmap: task_names has " + std::to_string(task_names.size()) +
                                " names for " + std::to_string(T) + " tasks");
  bool any_std = false;
  for (int k = 0; k < T; ++k)
    for (int i = 0; i <= k; ++i) any_std = any_std || (s.has(i, k) && s.stddev(i, k) > 0);
  const bool show_std = options.show_std && any_std;
  const double cw = 86, ch = show_std ? 50 : 40;
  std::vector<std::string> row_labels;
  for (int k = 0; k < T; ++k) row_labels.push_back("Stage " + std::to_string(k + 1));
  const double left = 34 + max_text_width(row_labels, 12) + 10;
  const double gap = 14;
  const double grid_w = cw * T + (options.show_stage_average ? gap + cw : 0);
  std::size_t label_lines = 1;
  std::vector<std::vector<std::string>> labels;
  for (const std::string& name : task_names) {
    labels.push_back(wrap(name, std::size_t((cw - 6) / (0.6 * 11))));
    label_lines = std::max(label_lines, labels.back().size());
  }
  const double top = 48;
  const double grid_h = ch * T;
  const double legend_x = left + grid_w + 28;
  const double width = legend_x + 16 + 12 + 40 + 10;
  const double bar_h = std::max(grid_h, 120.0);
  const std::string y_title = "Policy after stage";
  const double y_title_centre = std::max(top + grid_h / 2, text_width(y_title, 13) / 2 + 4);
  const double height = std::max({top + grid_h + 16 + 13.2 * double(label_lines) + 34, top + bar_h + 16,
                                  y_title_centre + text_width(y_title, 13) / 2 + 4});
  Canvas c(std::max(width, text_width(options.title, 16) + 40), height);
  c.title(options.title);

  const auto cell = [&](double x, double y, double rate, double sd, const std::string& extra) {
    c.rect(x + 1, y + 1, cw - 2, ch - 2, viridis(rate), extra);
    const std::string ink = rate < 0.6 ? "white" : "#111111";
    const double cy = y + ch / 2 + (show_std ? -2 : 5);
    c.text(x + cw / 2, cy, percent_label(rate), 14, "middle", "font-weight=\"bold\" fill=\"" + ink + "\"");
    if (show_std) c.text(x + cw / 2, cy + 16, "\xC2\xB1" + fixed1(sd * 100), 11, "middle", "fill=\"" + ink + "\"");
  };
  for (int k = 0; k < T; ++k) {
    const double y = top + ch * k;
    c.text(left - 10, y + ch / 2 + 4, row_labels[std::size_t(k)], 12, "end");
    for (int i = 0; i <= k; ++i) {
      const double x = left + cw * i;
      if (s.has(i, k)) cell(x, y, s.mean(i, k), s.stddev(i, k), "");
      else c.rect(x + 1, y + 1, cw - 2, ch - 2, "#f4f4f4", "stroke=\"#cccccc\" stroke-dasharray=\"3,3\"");
    }
    if (options.show_stage_average && k < s.completed_stages())
      cell(left + cw * T + gap, y, s.stage_average(k), s.stage_average_std(k), "stroke=\"#333333\" stroke-width=\"1.5\"");
  }
  const double label_y = top + grid_h + 17;
  for (int i = 0; i < T; ++i) c.text_lines(left + cw * i + cw / 2, label_y, labels[std::size_t(i)], 11);
  if (options.show_stage_average)
    c.raw("<text x=\"" + num(left + cw * T + gap + cw / 2) + "\" y=\"" + num(label_y) +
          "\" font-size=\"12\" text-anchor=\"middle\" font-weight=\"bold\">A<tspan font-size=\"9\" dy=\"3\">k</tspan></text>");
  c.text(left + cw * T / 2, top + grid_h + 16 + 13.2 * double(label_lines) + 22, "Evaluated task", 13, "middle");
  c.text(18, y_title_centre, y_title, 13, "middle", "", -90);

  // Colour legend: a vertical viridis bar from 0 % (bottom) to 100 % (top).
  c.raw("<defs><linearGradient id=\"viridis\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\">");
  for (int j = 0; j <= 8; ++j) c.raw("<stop offset=\"" + num(j / 8.0) + "\" stop-color=\"" + viridis(j / 8.0) + "\"/>");
  c.raw("</linearGradient></defs>");
  c.rect(legend_x, top, 16, bar_h, "url(#viridis)", "stroke=\"#333333\" stroke-width=\"0.8\"");
  for (int p = 0; p <= 100; p += 25) {
    const double y = top + bar_h * (1 - p / 100.0);
    c.line(legend_x + 16, y, legend_x + 20, y, "#333333");
    c.text(legend_x + 23, y + 4, std::to_string(p) + "%", 11);
  }
  return c.document();
}

// The documents (made by this header) in a grid of `columns` columns (0: all in one row), each
// cell top-left aligned, under an optional title.
inline std::string arrange(const std::vector<std::string>& documents, std::size_t columns = 0, const std::string& title = "") {
  const auto attribute = [](const std::string& doc, const std::string& name, std::size_t index) {
    const std::size_t root = doc.find("<svg ");
    const std::size_t end = root == std::string::npos ? root : doc.find('>', root);
    const std::string key = " " + name + "=\"";
    const std::size_t at = root == std::string::npos ? root : doc.find(key, root);
    if (at == std::string::npos || at > end)
      throw std::invalid_argument("arrange: documents[" + std::to_string(index) + "] has no root " + name + " attribute");
    return std::stod(doc.substr(at + key.size()));
  };
  if (columns == 0) columns = std::max<std::size_t>(documents.size(), 1);
  const std::size_t rows = (documents.size() + columns - 1) / columns;
  std::vector<double> col_w(columns, 0.0), row_h(rows, 0.0);
  for (std::size_t d = 0; d < documents.size(); ++d) {
    col_w[d % columns] = std::max(col_w[d % columns], attribute(documents[d], "width", d));
    row_h[d / columns] = std::max(row_h[d / columns], attribute(documents[d], "height", d));
  }
  const double top = title.empty() ? 0 : 40;
  double width = 0, height = top;
  for (double w : col_w) width += w;
  for (double h : row_h) height += h;
  detail::Canvas c(std::max(width, 1.0), std::max(height, 1.0));
  c.title(title);
  double y = top;
  for (std::size_t r = 0; r < rows; ++r) {
    double x = 0;
    for (std::size_t col = 0; col < columns && r * columns + col < documents.size(); ++col) {
      const std::string& doc = documents[r * columns + col];
      c.raw("<svg x=\"" + detail::num(x) + "\" y=\"" + detail::num(y) + "\" " + doc.substr(doc.find("<svg ") + 5));
      x += col_w[col];
    }
    y += row_h[r];
  }
  return c.document();
}

// The documents side by side in one row.
inline std::string side_by_side(const std::vector<std::string>& documents, const std::string& title = "") {
  return arrange(documents, 0, title);
}

// Writes `svg` to `file` atomically (a temporary in the same directory, then rename).
inline void write_svg_file(const std::filesystem::path& file, const std::string& svg) { cider::detail::write_file_atomic(file, {svg}); }

}  // namespace cider::svg
