#pragma once
// JSON of the continual layer's configs, from their field lists: the loop's ContinualConfig
// ({"rlpd": {...}, "trainer": {...}, "archive": {...}, "scratch_stage": ..., ...}) and the
// parts' (TeacherDistillationConfig, ArchiveReplayConfig, EwcConfig), read with read_config, whose
// enums (the distillation loss, the task sampling) are written by name. Reading overrides the
// fields present (at any depth) and rejects unknown fields and null, then checks every field's range.

#include "cider/algo/config_json.hpp"
#include "cider/continual/continual_config.hpp"
#include "cider/losses/distill.hpp"
#include "cider/data/task_sampler.hpp"

namespace cider {

inline void config_value_from_json(const json& j, DistillLoss& out, const std::string& path) {
  read_enum(j, out, path, distill_loss_from_string);
}
inline void config_value_from_json(const json& j, TaskSampling& out, const std::string& path) {
  read_enum(j, out, path, task_sampling_from_string);
}
inline json config_value_to_json(DistillLoss l) { return to_string(l); }
inline json config_value_to_json(TaskSampling s) { return to_string(s); }

inline json to_json(const ContinualConfig& c) { return write_fields(c); }

// `base` with the fields present in j; `source` (the file name, if any) prefixes every error,
// which names the field's path: "run.json: config.rlpd.adam_beta1: expected a value in [0, 1), found 1".
inline ContinualConfig continual_config_from_json(const json& j, ContinualConfig base = {}, const std::string& source = "") {
  const std::string path = source.empty() ? "config" : source + ": config";
  read_config(j, path, base);
  base.validate(path);
  return base;
}

}  // namespace cider
