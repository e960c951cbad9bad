#pragma once
// Umbrella header: everything in the core library (no simulator).

#include "cider/version.hpp"

#include "cider/autodiff/fused.hpp"
#include "cider/autodiff/gemm.hpp"
#include "cider/autodiff/grad_check.hpp"
#include "cider/autodiff/ops.hpp"
#include "cider/autodiff/tape.hpp"

#include "cider/nn/critic.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"
#include "cider/nn/layer_norm.hpp"
#include "cider/nn/linear.hpp"
#include "cider/nn/mlp.hpp"
#include "cider/nn/params.hpp"
#include "cider/nn/policy_runner.hpp"
#include "cider/nn/spatial_embedding.hpp"

#include "cider/optim/adam.hpp"
#include "cider/optim/polyak.hpp"

#include "cider/routing/gradient_router.hpp"
#include "cider/routing/router_json.hpp"

#include "cider/losses/bc.hpp"
#include "cider/losses/distill.hpp"
#include "cider/losses/ewc.hpp"
#include "cider/losses/td3bc.hpp"

#include "cider/data/archive_store.hpp"
#include "cider/data/augment.hpp"
#include "cider/data/checkpoint.hpp"
#include "cider/data/npy.hpp"
#include "cider/data/replay_buffer.hpp"
#include "cider/data/task_sampler.hpp"
#include "cider/data/teacher_cache.hpp"

#include "cider/algo/actor_critic.hpp"
#include "cider/algo/baselines/ewc.hpp"
#include "cider/algo/baselines/expert_run.hpp"
#include "cider/algo/baselines/offline.hpp"
#include "cider/algo/baselines/offline_report.hpp"
#include "cider/algo/config_json.hpp"
#include "cider/algo/continual_config_json.hpp"
#include "cider/algo/continual_report.hpp"
#include "cider/algo/interactive_distillation.hpp"
#include "cider/algo/online_trainer.hpp"
#include "cider/algo/point_reach_tasks.hpp"
#include "cider/algo/rlpd.hpp"

#include "cider/eval/evaluate.hpp"
#include "cider/eval/metrics.hpp"
#include "cider/eval/report.hpp"
#include "cider/eval/svg.hpp"

#include "cider/env/env.hpp"
#include "cider/env/point_reach.hpp"
