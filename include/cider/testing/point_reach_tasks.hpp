#pragma once
// A ready task sequence for trying the continual pieces: the first n tasks of a PointReach family
// with their scripted operators, owned together.

#include "cider/continual/continual_method.hpp"
#include "cider/env/point_reach.hpp"

#include <memory>
#include <string>
#include <vector>

namespace cider {

// Tasks 0..n-1 of the `family`-task PointReach family (goals 360/family degrees apart), named
// "reach<k>", operator k seeded 100 + k. tasks() only points at the environments and operators:
// keep this object alive while they are used (ContinualLoop, the offline baselines).
struct PointReachTasks {
  std::vector<std::unique_ptr<PointReach>> envs;
  std::vector<std::unique_ptr<PointReachOperator>> ops;

  explicit PointReachTasks(int n, int family = 3) {
    for (int k = 0; k < n; ++k) {
      envs.push_back(std::make_unique<PointReach>(point_reach_task(k, family), PointReachConfig{}, "reach" + std::to_string(k)));
      ops.push_back(std::make_unique<PointReachOperator>(*envs.back(), 100 + std::uint64_t(k)));
    }
  }
  std::vector<ContinualTask> tasks() const {
    std::vector<ContinualTask> t;
    for (std::size_t k = 0; k < envs.size(); ++k) t.push_back({envs[k]->name(), envs[k].get(), ops[k].get()});
    return t;
  }
};

}  // namespace cider
