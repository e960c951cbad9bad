#pragma once
// JSON form of the learner and trainer configs, from their field lists (core/config_fields.hpp).
// Reading starts from the defaults (the paper's settings), overrides the fields present, rejects
// unknown fields and null, then checks every field's range; writing emits every field, so a run's
// report records its full configuration.

#include "cider/algo/online_trainer.hpp"
#include "cider/algo/rlpd.hpp"
#include "cider/core/fields_json.hpp"
#include "cider/routing/router_json.hpp"

namespace cider {

// The values of the field lists that are not plain JSON types: enums by name, the routing table.
template <class Enum>
void read_enum(const json& j, Enum& out, const std::string& path, Enum (*from_string)(const std::string&)) {
  try {
    out = from_string(json_as<std::string>(j, path));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}
inline void config_value_from_json(const json& j, Activation& out, const std::string& path) {
  read_enum(j, out, path, activation_from_string);
}
inline json config_value_to_json(Activation a) { return to_string(a); }

// A preset name replaces the whole table; an object replaces only the streams it names, like every
// other config section ({"distill": ["actor"]} keeps the critic, actor and temperature rows).
inline void config_value_from_json(const json& j, GradientRouter& out, const std::string& path) {
  try {
    if (j.is_string()) {
      out = router_from_json(j);
      return;
    }
    const GradientRouter given = router_from_json(j);
    GradientRouter::Table table = out.table();
    for (const auto& [stream, groups] : given.table()) table[stream] = groups;
    out = GradientRouter(std::move(table));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
}
inline json config_value_to_json(const GradientRouter& r) { return router_to_json(r); }

inline json to_json(const MlpConfig& c) { return write_fields(c); }
inline json to_json(const ActorCriticConfig& c) { return write_fields(c); }
inline json to_json(const RlpdConfig& c) { return write_fields(c); }
inline json to_json(const TrainerConfig& c) { return write_fields(c); }

// The defaults with the fields present in j; `where` names j in errors ("run.json: rlpd").
inline RlpdConfig rlpd_config_from_json(const json& j, const std::string& where = "rlpd") {
  RlpdConfig c;
  read_config(j, where, c);
  c.validate(where);
  return c;
}

inline TrainerConfig trainer_config_from_json(const json& j, const std::string& where = "trainer") {
  TrainerConfig c;
  read_config(j, where, c);
  c.validate(where);
  return c;
}

}  // namespace cider
