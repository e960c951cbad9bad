#pragma once
// The one header that includes nlohmann_json (autodiff/ and nn/ compile without it): parsing,
// atomic file writes and checked member access. Every failure throws std::runtime_error naming the
// file, the field or the parse position, and the cause.

#include "cider/detail/fs.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace cider {

using json = nlohmann::json;

inline json parse_json(std::string_view text, const std::string& source) {
  try {
    return json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw std::runtime_error(source + ": invalid JSON at byte " + std::to_string(e.byte) + ": " + e.what());
  } catch (const json::exception& e) {  // e.g. a number that overflows a double
    throw std::runtime_error(source + ": invalid JSON: " + e.what());
  }
}

inline constexpr std::size_t kMaxJsonFileBytes = std::size_t(1) << 30;

inline json read_json_file(const std::filesystem::path& file) {
  const std::vector<char> bytes = detail::read_binary_file(file, kMaxJsonFileBytes);
  return parse_json(std::string_view(bytes.data(), bytes.size()), file.string());
}

// Writes `j` (pretty-printed, newline-terminated) atomically and durably.
inline void write_json_file(const std::filesystem::path& file, const json& j, int indent = 2) {
  const std::string text = j.dump(indent) + "\n";
  detail::write_file_atomic(file, {text});
}

// Member `key` of the object `obj`; errors name `where` (e.g. "manifest.json: tensors[2]") and the key.
inline const json& json_member(const json& obj, const std::string& key, const std::string& where) {
  if (!obj.is_object()) throw std::runtime_error(where + ": expected a JSON object, found " + obj.type_name());
  const auto it = obj.find(key);
  if (it == obj.end()) throw std::runtime_error(where + ": missing field '" + key + "'");
  return *it;
}

namespace detail {
template <class>
inline constexpr bool kIsVector = false;
template <class E, class A>
inline constexpr bool kIsVector<std::vector<E, A>> = true;

// Throws "<what>: expected <expected>, found <v, shortened>".
[[noreturn]] inline void throw_json_type_error(const json& v, const std::string& what, const char* expected) {
  std::string found = v.dump();
  if (found.size() > 80) found = found.substr(0, 77) + "...";
  throw std::runtime_error(what + ": expected " + expected + ", found " + found);
}
}  // namespace detail

// `v` converted to V, checking its JSON type and, for integers, the range of V (a number with a
// fraction is not an integer); vectors are converted element by element. `what` names the value
// in errors ("run.json: config.rlpd.gamma").
template <class V>
V json_as(const json& v, const std::string& what) {
  const char* expected = "a value of another type";
  bool ok = false;
  if constexpr (std::is_same_v<V, bool>) {
    expected = "a boolean";
    ok = v.is_boolean();
  } else if constexpr (std::is_integral_v<V>) {
    expected = std::is_signed_v<V> ? "an integer in range" : "a non-negative integer in range";
    if (v.is_number_unsigned())
      ok = v.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<V>::max());
    else if (v.is_number_integer()) {
      const std::int64_t i = v.get<std::int64_t>();
      ok = std::is_signed_v<V> ? i >= static_cast<std::int64_t>(std::numeric_limits<V>::min()) &&
                                     i <= static_cast<std::int64_t>(std::numeric_limits<V>::max())
                               : i >= 0 && static_cast<std::uint64_t>(i) <= static_cast<std::uint64_t>(std::numeric_limits<V>::max());
    }
  } else if constexpr (std::is_floating_point_v<V>) {
    expected = "a number";
    ok = v.is_number();
  } else if constexpr (std::is_same_v<V, std::string>) {
    expected = "a string";
    ok = v.is_string();
  } else if constexpr (detail::kIsVector<V>) {
    if (v.is_array()) {
      V out;
      out.reserve(v.size());
      for (std::size_t i = 0; i < v.size(); ++i)
        out.push_back(json_as<typename V::value_type>(v[i], what + "[" + std::to_string(i) + "]"));
      return out;
    }
    expected = "an array";
  } else {
    try {
      return v.get<V>();
    } catch (const json::exception& e) {
      throw std::runtime_error(what + ": " + e.what());
    }
  }
  if (!ok) detail::throw_json_type_error(v, what, expected);
  return v.get<V>();
}

// Member `key` of `obj` converted to V (see json_as); errors name `where` and the key.
template <class V>
V json_get(const json& obj, const std::string& key, const std::string& where) {
  return json_as<V>(json_member(obj, key, where), where + ": field '" + key + "'");
}

}  // namespace cider
