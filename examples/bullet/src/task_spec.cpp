#include "cider_bullet/tasks.hpp"

#include <stdexcept>
#include <string>

namespace cider_bullet {

Boxes table_boxes() { return {box(Vec3(0.40, 0.40, 0.01), Vec3(0.0, 0.10, -0.01))}; }

void widen_for_fit(TaskSpec& t, const Fit& fit) {
  if (!(fit.extra_clearance >= 0) || fit.extra_clearance > 0.01)
    throw std::invalid_argument("Fit: extra_clearance must be in [0, 0.01] m, got " + std::to_string(fit.extra_clearance));
  t.clearance += fit.extra_clearance;
  t.success.lateral += fit.extra_clearance;
  t.success.rotation += fit.extra_clearance / t.lever;
}

std::vector<TaskSpec> all_tasks(const Fit& fit) {
  return {socket_insertion(fit), toothbrush_hanging(fit), phone_box_closing(fit),
          connector_plugging(fit), safety_hook_coupling(fit), chip_tray_placement(fit)};
}

TaskSpec task_by_name(const std::string& name, const Fit& fit) {
  std::string known;
  for (TaskSpec& t : all_tasks(fit)) {
    if (t.name == name) return t;
    known += (known.empty() ? "" : ", ") + t.name;
  }
  throw std::invalid_argument("unknown task '" + name + "' (known: " + known + ")");
}

}  // namespace cider_bullet
