#pragma once
// JSON of the field lists (core/config_fields.hpp), read in one of two ways:
//   read_config(j, path, config)    overrides the fields present in j on a struct that already
//       holds the defaults (or a base config): absent fields keep their values, null is refused
//       (it would otherwise read as "default"), and so are keys nobody reads (a typo in a config
//       must not silently fall back to a default). Errors name the field's path
//       ("run.json: config.rlpd.gamma: ..."). Ranges are checked by check_config, not here.
//   read_record(j, where, record)   reads a record a program wrote (a report, a trainer's state):
//       every field is required but the optional and omit_if ones, and other keys are ignored
//       (files also carry derived numbers for their readers). Errors name the file and the field
//       ("r.json: field 'method': expected a string, found 3", "r.json: missing field 'tasks'"),
//       a nested record's by its path ("r.json: stages[1].learning_curve: field 'success'[0]: ...").
// write_fields(x) writes both: every field, sections and structs as nested objects, an omit_if
// field only when it differs from its absent value.

#include "cider/core/config_fields.hpp"
#include "cider/detail/json.hpp"

#include <deque>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace cider {

template <class C>
void read_config(const json& j, const std::string& path, C& config);
template <class R>
void read_record(const json& j, const std::string& where, R& record);
template <class S>
json write_fields(const S& s);

namespace detail {
struct AnyVisitor {};
template <class V, class = void>
inline constexpr bool kHasFieldList = false;
template <class V>
inline constexpr bool kHasFieldList<V, std::void_t<decltype(V::fields(std::declval<V&>(), std::declval<AnyVisitor&>()))>> = true;
// A struct with a field list, or a vector of them.
template <class V>
inline constexpr bool kHoldsRecords = kHasFieldList<V>;
template <class E, class A>
inline constexpr bool kHoldsRecords<std::vector<E, A>> = kHasFieldList<E>;
}  // namespace detail

// Conversion of one value. A struct with a field list is read as a record; enums, the routing
// table and value types of their own add overloads found by ADL.
template <class V>
void config_value_from_json(const json& j, V& out, const std::string& path) {
  if constexpr (detail::kHasFieldList<V>) read_record(j, path, out);
  else out = json_as<V>(j, path);
}
template <class V>
json config_value_to_json(const V& v) {
  if constexpr (detail::kHasFieldList<V>) return write_fields(v);
  else return json(v);
}

namespace detail {
// A JSON array read element by element ("path[3]: expected a number, found \"x\"").
template <class Sequence>
void sequence_from_json(const json& j, Sequence& out, const std::string& path);
template <class Sequence>
json sequence_to_json(const Sequence& values);
}  // namespace detail

template <class E, class A>
void config_value_from_json(const json& j, std::vector<E, A>& out, const std::string& path) {
  detail::sequence_from_json(j, out, path);
}
template <class E, class A>
void config_value_from_json(const json& j, std::deque<E, A>& out, const std::string& path) {
  detail::sequence_from_json(j, out, path);
}
template <class E, class A>
json config_value_to_json(const std::vector<E, A>& values) {
  return detail::sequence_to_json(values);
}
template <class E, class A>
json config_value_to_json(const std::deque<E, A>& values) {
  return detail::sequence_to_json(values);
}

namespace detail {

template <class Sequence>
void sequence_from_json(const json& j, Sequence& out, const std::string& path) {
  if (!j.is_array()) throw_json_type_error(j, path, "an array");
  Sequence read;
  for (std::size_t i = 0; i < j.size(); ++i) {
    typename Sequence::value_type element{};
    config_value_from_json(j[i], element, path + "[" + std::to_string(i) + "]");
    read.push_back(std::move(element));
  }
  out = std::move(read);
}

template <class Sequence>
json sequence_to_json(const Sequence& values) {
  json out = json::array();
  for (const auto& v : values) out.push_back(config_value_to_json(v));
  return out;
}

// The visitor of read_config.
class ConfigReader {
 public:
  ConfigReader(const json& object, std::string where) : object_(object), where_(std::move(where)) {
    if (!object.is_object()) throw std::runtime_error(where_ + ": expected a JSON object, found " + object.type_name());
  }

  template <class V>
  void number(const char* key, V& value, const Range&) {
    read(key, value);
  }
  template <class V>
  void value(const char* key, V& value) {
    read(key, value);
  }
  template <class V>
  void optional(const char* key, V& value) {
    read(key, value);
  }
  template <class V>
  void omit_if(const char* key, V& value, const V&) {
    read(key, value);
  }
  template <class C>
  void section(const char* key, C& config) {
    if (const json* v = member(key)) read_config(*v, path(key), config);
  }
  void require(bool, const char*) {}

  void finish() const {
    for (const auto& item : object_.items())
      if (!seen_.count(item.key())) throw std::runtime_error(where_ + ": unknown field '" + item.key() + "'");
  }

 private:
  template <class V>
  void read(const std::string& key, V& value) {
    if (const json* v = member(key)) config_value_from_json(*v, value, path(key));
  }
  std::string path(const std::string& key) const { return where_ + "." + key; }
  // The member `key` (marked as read), nullptr if absent; null is refused.
  const json* member(const std::string& key) {
    seen_.insert(key);
    const auto it = object_.find(key);
    if (it == object_.end()) return nullptr;
    if (it->is_null()) throw std::runtime_error(path(key) + ": null is not a value (omit the field to keep its default)");
    return &*it;
  }

  const json& object_;
  std::string where_;
  std::set<std::string> seen_;
};

// The visitor of read_record.
class RecordReader {
 public:
  RecordReader(const json& object, std::string where) : object_(object), where_(std::move(where)) {
    if (!object.is_object()) throw std::runtime_error(where_ + ": expected a JSON object, found " + object.type_name());
  }

  template <class V>
  void number(const char* key, V& value, const Range&) {
    read(key, value);
  }
  template <class V>
  void value(const char* key, V& value) {
    read(key, value);
  }
  template <class V>
  void optional(const char* key, V& value) {
    if (object_.contains(key)) read(key, value);
  }
  template <class V>
  void omit_if(const char* key, V& value, const V& absent) {
    if (object_.contains(key)) read(key, value);
    else value = absent;
  }
  template <class C>
  void section(const char* key, C& record) {
    read(key, record);
  }
  void require(bool, const char*) {}

 private:
  template <class V>
  void read(const char* key, V& value) {
    const std::string path = kHoldsRecords<V> ? where_ + (where_.find(": ") == std::string::npos ? ": " : ".") + key
                                              : where_ + ": field '" + key + "'";
    config_value_from_json(json_member(object_, key, where_), value, path);
  }

  const json& object_;
  std::string where_;
};

// The visitor of write_fields.
class FieldWriter {
 public:
  template <class V>
  void number(const char* key, const V& value, const Range&) {
    out[key] = config_value_to_json(value);
  }
  template <class V>
  void value(const char* key, const V& value) {
    out[key] = config_value_to_json(value);
  }
  template <class V>
  void optional(const char* key, const V& value) {
    out[key] = config_value_to_json(value);
  }
  template <class V>
  void omit_if(const char* key, const V& value, const V& absent) {
    if (!(value == absent)) out[key] = config_value_to_json(value);
  }
  template <class C>
  void section(const char* key, const C& config) {
    out[key] = write_fields(config);
  }
  void require(bool, const char*) {}

  json out = json::object();
};

}  // namespace detail

template <class C>
void read_config(const json& j, const std::string& path, C& config) {
  detail::ConfigReader reader(j, path);
  C::fields(config, reader);
  reader.finish();
}

template <class R>
void read_record(const json& j, const std::string& where, R& record) {
  detail::RecordReader reader(j, where);
  R::fields(record, reader);
}

template <class S>
json write_fields(const S& s) {
  detail::FieldWriter writer;
  S::fields(s, writer);
  return std::move(writer.out);
}

}  // namespace cider
