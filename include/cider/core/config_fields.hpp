#pragma once
// Field lists: how a config (or a record a file holds) declares its fields once, and the range
// checks that walk them. This header needs no JSON; core/fields_json.hpp reads and writes the lists.
//
// A struct declares its fields once, in
//   template <class Self, class Visit> static void fields(Self& s, Visit& v)
// (Self is the struct or const struct) calling, in order,
//   v.number(name, member, range)     a number (or a vector of numbers), each in range
//   v.value(name, member)             any other value: bool, string, enum, routing table, a type
//                                     with its own config_value_{from,to}_json, a struct with a
//                                     field list, a vector or deque of these
//   v.section(name, member)           a nested config with its own field list (a config's sections
//                                     override field by field and have their ranges checked)
//   v.optional(name, member)          a value files from older versions may lack: it then keeps
//                                     the value it had; always written
//   v.omit_if(name, member, absent)   a value written only when it differs from `absent`, which
//                                     a file without it reads as
//   v.require(ok, what)               a relation between fields ("log_std_min < log_std_max")
// `name` is the field's JSON name. A visitor implements all of these; JSON reading and writing,
// check_config and the documentation's range table are visitors of the one list.

#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace cider {

// An interval of finite values; either end may be open.
struct Range {
  double min, max;
  bool min_open = false, max_open = false;

  static constexpr Range closed(double min, double max) { return {min, max, false, false}; }
  static constexpr Range left_open(double min, double max) { return {min, max, true, false}; }   // (min, max]
  static constexpr Range right_open(double min, double max) { return {min, max, false, true}; }  // [min, max)

  bool contains(double v) const {
    return std::isfinite(v) && (min_open ? v > min : v >= min) && (max_open ? v < max : v <= max);
  }
  // "[0, 1)", "(0, 1]", "[1, 1e+06]".
  std::string describe() const {
    return (min_open ? "(" : "[") + number_text(min) + ", " + number_text(max) + (max_open ? ")" : "]");
  }
  // The shortest text that reads back as v ("0.999", "1e+300", "nan").
  static std::string number_text(double v) {
    char buf[32];
    const auto end = std::to_chars(buf, buf + sizeof buf, v).ptr;
    return std::string(buf, end);
  }
};

// Limits shared by several configs.
inline constexpr double kMaxWidth = 65536;      // layer widths and feature counts
inline constexpr double kMaxBatch = 1 << 20;    // minibatch sizes
inline constexpr double kMaxSteps = 1e12;       // env steps, intervals and budgets
inline constexpr double kMaxCapacity = 1e9;     // transitions held in memory
inline constexpr double kMaxEpisodes = 1e6;     // episode and evaluation counts

template <class C>
void check_config(const C& config, const std::string& path);

namespace detail {

// The visitor behind check_config: throws std::invalid_argument naming the field's path, its
// range and the value found.
class RangeCheck {
 public:
  explicit RangeCheck(std::string path) : path_(std::move(path)) {}

  template <class V>
  void number(const char* name, const V& value, const Range& range) const {
    check(path_ + "." + name, value, range);
  }
  template <class V>
  void number(const char* name, const std::vector<V>& values, const Range& range) const {
    for (std::size_t i = 0; i < values.size(); ++i) check(path_ + "." + name + "[" + std::to_string(i) + "]", values[i], range);
  }
  template <class V>
  void value(const char*, const V&) const {}
  template <class V>
  void optional(const char*, const V&) const {}
  template <class V>
  void omit_if(const char*, const V&, const V&) const {}
  template <class C>
  void section(const char* name, const C& config) const {
    check_config(config, path_ + "." + name);
  }
  void require(bool ok, const char* what) const {
    if (!ok) throw std::invalid_argument(path_ + ": " + what);
  }

 private:
  template <class V>
  static void check(const std::string& path, const V& value, const Range& range) {
    static_assert(std::is_arithmetic_v<V>);
    if (range.contains(static_cast<double>(value))) return;
    const std::string found = std::is_integral_v<V> ? std::to_string(value) : Range::number_text(static_cast<double>(value));
    throw std::invalid_argument(path + ": expected a value in " + range.describe() + ", found " + found);
  }

  std::string path_;
};

// (JSON path, range) of every numeric field, for the documentation; other fields get "".
class RangeList {
 public:
  explicit RangeList(std::string path, std::vector<std::pair<std::string, std::string>>* out) : path_(std::move(path)), out_(out) {}
  template <class V>
  void number(const char* name, const V&, const Range& range) {
    out_->emplace_back(path_ + name, range.describe());
  }
  template <class V>
  void value(const char* name, const V&) {
    out_->emplace_back(path_ + name, "");
  }
  template <class V>
  void optional(const char* name, const V&) {
    out_->emplace_back(path_ + name, "");
  }
  template <class V>
  void omit_if(const char* name, const V&, const V&) {
    out_->emplace_back(path_ + name, "");
  }
  template <class C>
  void section(const char* name, const C& config) {
    RangeList inner(path_ + name + ".", out_);
    C::fields(config, inner);
  }
  void require(bool, const char*) {}

 private:
  std::string path_;
  std::vector<std::pair<std::string, std::string>>* out_;
};

template <class C>
std::vector<std::pair<std::string, std::string>> config_ranges(const C& config, const std::string& prefix = "") {
  std::vector<std::pair<std::string, std::string>> out;
  RangeList list(prefix, &out);
  C::fields(config, list);
  return out;
}

}  // namespace detail

// Checks every field of `config` (and of its sections) against its range, and its relations;
// `path` names the config in errors ("run.json: config.rlpd", "RlpdConfig"). Throws
// std::invalid_argument naming the field's path, its range and the value found.
template <class C>
void check_config(const C& config, const std::string& path) {
  detail::RangeCheck check(path);
  C::fields(config, check);
}

}  // namespace cider
