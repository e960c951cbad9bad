#pragma once
// Which loss stream may update which parameter group. A stream's tape is given the stream's mask,
// so every group outside it is a constant on that tape: no gradient can leak into it. Presets
// follow the paper: "default" (critic -> encoder + critic; actor -> actor only; distill ->
// encoder + actor), "both" (the actor stream also updates the encoder) and "frozen" (neither
// actor nor distill updates the encoder).

#include "cider/core/params.hpp"

#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

namespace groups {
inline const std::string encoder = "encoder";
inline const std::string actor = "actor";
inline const std::string critic = "critic";
inline const std::string temperature = "temperature";
}  // namespace groups

namespace streams {
inline const std::string critic = "critic";
inline const std::string actor = "actor";
inline const std::string temperature = "temperature";
inline const std::string distill = "distill";
}  // namespace streams

class GradientRouter {
 public:
  using Table = std::map<std::string, std::set<std::string>>;

  GradientRouter() = default;
  explicit GradientRouter(Table table) : table_(std::move(table)) {}

  static GradientRouter preset(const std::string& name) {
    Table t{{streams::critic, {groups::encoder, groups::critic}},
            {streams::actor, {groups::actor}},
            {streams::temperature, {groups::temperature}},
            {streams::distill, {groups::encoder, groups::actor}}};
    if (name == "both") t[streams::actor].insert(groups::encoder);
    else if (name == "frozen") t[streams::distill].erase(groups::encoder);
    else if (name != "default")
      throw std::invalid_argument("GradientRouter: unknown preset '" + name + "' (expected default, both or frozen)");
    return GradientRouter(std::move(t));
  }

  GradientRouter& allow(const std::string& stream, const std::string& group) {
    table_[stream].insert(group);
    return *this;
  }
  GradientRouter& block(const std::string& stream, const std::string& group) {
    table_[stream].erase(group);
    return *this;
  }
  bool allowed(const std::string& stream, const std::string& group) const {
    const auto it = table_.find(stream);
    return it != table_.end() && it->second.count(group) > 0;
  }
  bool has_stream(const std::string& stream) const { return table_.count(stream) > 0; }
  const Table& table() const { return table_; }

  // The groups this stream may update, as indices into the store. A routed group the store does not
  // have is an error (a typo in a config would otherwise silently freeze a network).
  template <class T>
  GroupMask mask(const std::string& stream, const ParamStore<T>& store) const {
    const auto it = table_.find(stream);
    if (it == table_.end()) throw std::invalid_argument("GradientRouter: no stream named '" + stream + "'");
    GroupMask m;
    for (const std::string& g : it->second) {
      const int index = store.find_group(g);
      if (index < 0)
        throw std::invalid_argument("GradientRouter: stream '" + stream + "' routes to group '" + g +
                                    "', which the parameter store does not have");
      m.allow(index);
    }
    return m;
  }

  bool operator==(const GradientRouter& o) const { return table_ == o.table_; }

 private:
  Table table_;
};

// Gradient norm per stream and group, recorded after a stream's backward pass and before its
// optimiser step (which zeroes the gradients). Blocked groups show exactly zero.
struct RoutingReport {
  std::map<std::string, std::map<std::string, double>> norms;

  template <class T>
  void record(const std::string& stream, const ParamStore<T>& store) {
    auto& row = norms[stream];
    for (int g = 0; g < store.num_groups(); ++g)
      row[store.group_at(g).name] = std::sqrt(double(store.grads(g).squaredNorm()));
  }
  double norm(const std::string& stream, const std::string& group) const {
    const auto s = norms.find(stream);
    if (s == norms.end()) return 0.0;
    const auto g = s->second.find(group);
    return g == s->second.end() ? 0.0 : g->second;
  }
};

}  // namespace cider
