#pragma once
// The six tasks, standing in for the paper's, and look-up by name.

#include "cider_bullet/task_spec.hpp"
#include "cider_bullet/tasks/chip_tray_placement.hpp"
#include "cider_bullet/tasks/connector_plugging.hpp"
#include "cider_bullet/tasks/phone_box_closing.hpp"
#include "cider_bullet/tasks/safety_hook_coupling.hpp"
#include "cider_bullet/tasks/socket_insertion.hpp"
#include "cider_bullet/tasks/toothbrush_hanging.hpp"

#include <string>
#include <vector>

namespace cider_bullet {

// The six tasks in the paper's order.
std::vector<TaskSpec> all_tasks(const Fit& fit = {});
// By name (as in TaskSpec::name); throws std::invalid_argument listing the known names.
TaskSpec task_by_name(const std::string& name, const Fit& fit = {});

}  // namespace cider_bullet
