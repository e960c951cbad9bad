#pragma once
// JSON form of the learner and trainer configs. Reading starts from the defaults (the paper's
// settings), overrides the fields present, and rejects unknown fields; writing emits every field,
// so a run's report records its full configuration.

#include "cider/algo/online_trainer.hpp"
#include "cider/algo/rlpd.hpp"
#include "cider/detail/config_reader.hpp"
#include "cider/routing/router_json.hpp"

namespace cider {

inline json to_json(const MlpConfig& c) {
  const char* act = c.activation == Activation::Tanh ? "tanh" : c.activation == Activation::Relu ? "relu" : "identity";
  return {{"hidden", c.hidden}, {"layer_norm", c.layer_norm}, {"activation", act}};
}
inline void read_mlp(const json& j, const std::string& where, MlpConfig& c) {
  detail::ConfigReader r(j, where);
  std::string act = to_json(c)["activation"];
  r.read("hidden", c.hidden).read("layer_norm", c.layer_norm).read("activation", act).finish();
  c.activation = activation_from_string(act);
  for (int h : c.hidden)
    if (h <= 0) throw std::invalid_argument(where + ".hidden: widths must be positive");
}

inline json to_json(const ActorCriticConfig& c) {
  return {{"state_features", c.state_features}, {"trunk_features", c.trunk_features}, {"image_features", c.image_features},
          {"num_masks", c.num_masks},           {"actor", to_json(c.actor_trunk)},   {"log_std_min", c.log_std_min},
          {"log_std_max", c.log_std_max},       {"critic_members", c.critic_members}, {"critic", to_json(c.critic_mlp)},
          {"init_temperature", c.init_temperature}};
}
inline void read_model(const json& j, const std::string& where, ActorCriticConfig& c) {
  detail::ConfigReader r(j, where);
  r.read("state_features", c.state_features)
      .read("trunk_features", c.trunk_features)
      .read("image_features", c.image_features)
      .read("num_masks", c.num_masks)
      .nested("actor", [&](const json& v, const std::string& w) { read_mlp(v, w, c.actor_trunk); })
      .read("log_std_min", c.log_std_min)
      .read("log_std_max", c.log_std_max)
      .read("critic_members", c.critic_members)
      .nested("critic", [&](const json& v, const std::string& w) { read_mlp(v, w, c.critic_mlp); })
      .read("init_temperature", c.init_temperature)
      .finish();
}

inline json to_json(const RlpdConfig& c) {
  return {{"model", to_json(c.model)},
          {"gamma", c.gamma},
          {"tau", c.tau},
          {"lr", c.adam.lr},
          {"adam_beta1", c.adam.beta1},
          {"adam_beta2", c.adam.beta2},
          {"adam_eps", c.adam.eps},
          {"batch_size", c.batch_size},
          {"critic_actor_ratio", c.critic_actor_ratio},
          {"target_entropy", c.target_entropy},
          {"entropy_backup", c.entropy_backup},
          {"bc_weight", c.bc_weight},
          {"augment_pad", c.augment_pad},
          {"routing", router_to_json(c.routing)}};
}
inline RlpdConfig rlpd_config_from_json(const json& j, const std::string& where = "rlpd") {
  RlpdConfig c;
  detail::ConfigReader r(j, where);
  r.nested("model", [&](const json& v, const std::string& w) { read_model(v, w, c.model); })
      .read("gamma", c.gamma)
      .read("tau", c.tau)
      .read("lr", c.adam.lr)
      .read("adam_beta1", c.adam.beta1)
      .read("adam_beta2", c.adam.beta2)
      .read("adam_eps", c.adam.eps)
      .read("batch_size", c.batch_size)
      .read("critic_actor_ratio", c.critic_actor_ratio)
      .read("target_entropy", c.target_entropy)
      .read("entropy_backup", c.entropy_backup)
      .read("bc_weight", c.bc_weight)
      .read("augment_pad", c.augment_pad)
      .nested("routing", [&](const json& v, const std::string&) { c.routing = router_from_json(v); })
      .finish();
  c.validate();
  return c;
}

inline json to_json(const TrainerConfig& c) {
  return {{"demonstrations", c.demonstrations},     {"max_env_steps", c.max_env_steps},
          {"learner_steps_per_env_step", c.learner_steps_per_env_step},
          {"learning_starts", c.learning_starts},   {"eval_interval", c.eval_interval},
          {"eval_episodes", c.eval_episodes},       {"success_threshold", c.success_threshold},
          {"success_streak", c.success_streak},     {"bootstrap_into_takeover", c.bootstrap_into_takeover},
          {"restore_best", c.restore_best},
          {"stop_on_success", c.stop_on_success},   {"online_capacity", c.online_capacity},
          {"demo_capacity", c.demo_capacity},       {"log_interval", c.log_interval},
          {"checkpoint_dir", c.checkpoint_dir},     {"checkpoint_interval", c.checkpoint_interval}};
}
inline TrainerConfig trainer_config_from_json(const json& j, const std::string& where = "trainer") {
  TrainerConfig c;
  detail::ConfigReader r(j, where);
  r.read("demonstrations", c.demonstrations)
      .read("max_env_steps", c.max_env_steps)
      .read("learner_steps_per_env_step", c.learner_steps_per_env_step)
      .read("learning_starts", c.learning_starts)
      .read("eval_interval", c.eval_interval)
      .read("eval_episodes", c.eval_episodes)
      .read("success_threshold", c.success_threshold)
      .read("success_streak", c.success_streak)
      .read("stop_on_success", c.stop_on_success)
      .read("bootstrap_into_takeover", c.bootstrap_into_takeover)
      .read("restore_best", c.restore_best)
      .read("online_capacity", c.online_capacity)
      .read("demo_capacity", c.demo_capacity)
      .read("log_interval", c.log_interval)
      .read("checkpoint_dir", c.checkpoint_dir)
      .read("checkpoint_interval", c.checkpoint_interval)
      .finish();
  c.validate();
  return c;
}

}  // namespace cider
