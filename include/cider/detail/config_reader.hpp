#pragma once
// Reads a JSON config object into a struct that already holds the defaults (or a base config):
// every present field is type-checked and copied, absent fields keep their values, null is
// refused (it would otherwise read as "default"), and finish() rejects keys nobody read (a typo
// in a config must not silently fall back to a default). Errors name the field's path, e.g.
// "run.json: config.rlpd.gamma". It is also the reading visitor of the field lists
// (detail/config_fields.hpp): read_config(j, path, config) reads every listed field.

#include "cider/detail/config_fields.hpp"
#include "cider/detail/json.hpp"

#include <set>
#include <string>

namespace cider {

// Conversion of one config value; enums and the routing table add overloads found by ADL.
template <class V>
void config_value_from_json(const json& j, V& out, const std::string& path) {
  out = json_as<V>(j, path);
}
template <class V>
json config_value_to_json(const V& v) {
  return json(v);
}

namespace detail {

class ConfigReader {
 public:
  ConfigReader(const json& object, std::string where) : object_(object), where_(std::move(where)) {
    if (!object.is_object()) throw std::runtime_error(where_ + ": expected a JSON object, found " + object.type_name());
  }

  template <class V>
  ConfigReader& read(const std::string& key, V& value) {
    if (const json* v = member(key)) config_value_from_json(*v, value, path(key));
    return *this;
  }
  // A nested object handed to `parse(const json&, const std::string& where)`, if present.
  template <class Parse>
  ConfigReader& nested(const std::string& key, Parse&& parse) {
    if (const json* v = member(key)) parse(*v, path(key));
    return *this;
  }
  bool has(const std::string& key) const { return object_.contains(key); }

  void finish() const {
    for (const auto& item : object_.items())
      if (!seen_.count(item.key())) throw std::runtime_error(where_ + ": unknown field '" + item.key() + "'");
  }

  // The field-list visitor (see config_fields.hpp).
  template <class V>
  void number(const char* key, V& value, const Range&) {
    read(key, value);
  }
  template <class V>
  void value(const char* key, V& value) {
    read(key, value);
  }
  template <class C>
  void section(const char* key, C& config);
  void require(bool, const char*) {}

 private:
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

// Overrides the fields of `config` present in `j` (an object), recursively, and rejects unknown
// fields; `path` names `j` in errors. Ranges are checked by check_config, not here.
template <class C>
void read_config(const json& j, const std::string& path, C& config) {
  ConfigReader reader(j, path);
  C::fields(config, reader);
  reader.finish();
}

template <class C>
void ConfigReader::section(const char* key, C& config) {
  nested(key, [&](const json& j, const std::string& p) { read_config(j, p, config); });
}

// The writing visitor: every listed field, sections as nested objects.
class ConfigWriter {
 public:
  template <class V>
  void number(const char* key, const V& value, const Range&) {
    out[key] = config_value_to_json(value);
  }
  template <class V>
  void value(const char* key, const V& value) {
    out[key] = config_value_to_json(value);
  }
  template <class C>
  void section(const char* key, const C& config);
  void require(bool, const char*) {}

  json out = json::object();
};

template <class C>
json write_config(const C& config) {
  ConfigWriter writer;
  C::fields(config, writer);
  return std::move(writer.out);
}

template <class C>
void ConfigWriter::section(const char* key, const C& config) {
  out[key] = write_config(config);
}

}  // namespace detail
}  // namespace cider
