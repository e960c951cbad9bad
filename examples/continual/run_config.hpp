#pragma once
// The drivers' configuration: what cider_continual reads from --config and prints with
// --print-config, what the Python module takes as its config dict, and the "config" of every
// report.json. It is the stage loop's ContinualConfig and the parts' configs, all at the top level
// under the names the kept reports and users' files use ("distill_ratio", "loss",
// "replay_to_actor", ...), and two fields that say what the method is made of. The method itself is
// built from it by name (online_methods.hpp).

#include "cider/continual/archive_replay.hpp"
#include "cider/continual/continual_config_json.hpp"
#include "cider/continual/teacher_distillation.hpp"

#include <stdexcept>
#include <string>
#include <tuple>

struct RunConfig {
  cider::ContinualConfig loop;
  cider::TeacherDistillationConfig distillation;  // CIDER's retention stream; DisCoRL's batch, Adam, loss and sampling
  cider::ArchiveReplayConfig replay;              // Finetune+Replay's
  // Whether the method has a retention objective (distillation) and a replay policy: set by the
  // method (online_methods.hpp; the offline methods keep the defaults), recorded for the reports'
  // readers. A config may repeat them but not change them: the method is chosen by name.
  bool distill = true;
  bool replay_old = false;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    cider::ContinualConfig::fields(c.loop, v);
    v.value("distill", c.distill);
    v.value("replay_old", c.replay_old);
    cider::ArchiveReplayConfig::fields(c.replay, v);
    cider::TeacherDistillationConfig::fields(c.distillation, v);
  }
  void validate(const std::string& where = "config") const {
    cider::check_config(*this, where);
    distillation.adam.validate(where + ".distill_adam");
  }
};

inline cider::json to_json(const RunConfig& c) { return cider::write_fields(c); }

// `base` with the fields present in j; `source` (the file name, if any) prefixes every error,
// which names the field's path, as cider::continual_config_from_json does.
inline RunConfig run_config_from_json(const cider::json& j, RunConfig base, const std::string& source = "") {
  const std::string path = source.empty() ? "config" : source + ": config";
  const bool distill = base.distill, replay_old = base.replay_old;
  cider::read_config(j, path, base);
  base.validate(path);
  for (const auto& [name, set, method] : {std::tuple{"distill", base.distill, distill}, std::tuple{"replay_old", base.replay_old, replay_old}})
    if (set != method)
      throw std::invalid_argument(path + "." + name + ": " + (set ? "true" : "false") + " does not describe the method, which has " +
                                  (method ? "true" : "false") + " (choose the method by its name, --method)");
  return base;
}
