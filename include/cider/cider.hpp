#pragma once
// Umbrella header: the library's layers, from the core types to the continual learner (no
// simulator, no baselines, no pictures). The layers, each including only those below it (checked
// by scripts/check_layers.py):
//   detail/, version.hpp   internal helpers (files, JSON, seeds)
//   core/                  Matrix, ParamStore, the environment interface, config field lists
//   autodiff/              the tape, operations, GEMM
//   nn/ optim/ routing/    modules; Adam and Polyak; gradient routing
//   losses/                losses as functions of variables
//   data/                  .npy, checkpoints, replay buffers, archives, samplers
//   env/ eval/             a reference environment; evaluation, metrics, run reports (numbers)
//   algo/                  the actor-critic, RLPD, the online trainer, the teacher cache
//   continual/             the continual stage loop, the parts of a method (teacher
//                          distillation, archive replay, EWC) and the methods composed of them
// Above them, included on their own: baselines/ (TD3+BC, the offline methods), fleet/
// (actors and a learner over ZeroMQ, target cider::fleet), tools/
// (SVG pictures and Markdown from reports) and testing/ (ready task sequences for tests).

#include "cider/version.hpp"

#include "cider/core/env.hpp"
#include "cider/core/params.hpp"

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
#include "cider/nn/policy_runner.hpp"
#include "cider/nn/spatial_embedding.hpp"

#include "cider/optim/adam.hpp"
#include "cider/optim/polyak.hpp"

#include "cider/routing/gradient_router.hpp"
#include "cider/routing/router_json.hpp"

#include "cider/losses/bc.hpp"
#include "cider/losses/distill.hpp"

#include "cider/data/archive_store.hpp"
#include "cider/data/augment.hpp"
#include "cider/data/checkpoint.hpp"
#include "cider/data/model_checkpoint.hpp"
#include "cider/data/npy.hpp"
#include "cider/data/replay_buffer.hpp"
#include "cider/data/task_sampler.hpp"

#include "cider/env/point_reach.hpp"

#include "cider/eval/evaluate.hpp"
#include "cider/eval/metrics.hpp"
#include "cider/eval/report.hpp"

#include "cider/algo/actor_critic.hpp"
#include "cider/algo/config_json.hpp"
#include "cider/algo/critic_check.hpp"
#include "cider/algo/online_trainer.hpp"
#include "cider/algo/policy_snapshot.hpp"
#include "cider/algo/rlpd.hpp"
#include "cider/algo/teacher_cache.hpp"

#include "cider/continual/continual_config_json.hpp"
#include "cider/continual/continual_loop.hpp"
#include "cider/continual/continual_report.hpp"
#include "cider/continual/methods.hpp"
