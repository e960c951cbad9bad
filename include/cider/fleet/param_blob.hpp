#pragma once
// The deployable parameters (by default the `encoder` and `actor` groups of a ParamStore) as one
// flat blob: what the learner publishes and an actor applies. An update is applied only after its
// layout (group names, sizes, scalar type) matched the live store, so a mismatched learner can
// never write into an actor's parameters.

#include "cider/fleet/messages.hpp"
#include "cider/core/params.hpp"
#include "cider/routing/gradient_router.hpp"

#include <cstring>
#include <string>
#include <vector>

namespace cider::fleet {

inline std::vector<std::string> default_policy_groups() { return {groups::encoder, groups::actor}; }

template <class T>
std::vector<GroupLayout> policy_layout(const ParamStore<T>& store, const std::vector<std::string>& names) {
  std::vector<GroupLayout> out;
  for (const std::string& n : names) out.push_back({n, std::uint64_t(store.values(store.require_group(n)).size())});
  return out;
}

// Concatenates the groups' values into `blob` (resized once, then reused).
template <class T>
void pack_policy(const ParamStore<T>& store, const std::vector<std::string>& names, std::vector<T>& blob) {
  std::size_t total = 0;
  for (const std::string& n : names) total += std::size_t(store.values(store.require_group(n)).size());
  blob.resize(total);
  std::size_t at = 0;
  for (const std::string& n : names) {
    const VectorX<T>& v = store.values(store.require_group(n));
    std::memcpy(blob.data() + at, v.data(), sizeof(T) * std::size_t(v.size()));
    at += std::size_t(v.size());
  }
}

// Throws std::invalid_argument naming the first difference between the update and the store.
template <class T>
void check_policy_update(const ParamUpdate& u, const ParamStore<T>& store, const std::vector<std::string>& names) {
  if (u.dtype != dtype_of<T>())
    throw std::invalid_argument(std::string("fleet parameters: dtype ") + dtype_name(std::uint8_t(u.dtype)) + ", this actor uses " +
                                dtype_name(std::uint8_t(dtype_of<T>())));
  if (u.groups.size() != names.size())
    throw std::invalid_argument("fleet parameters: " + std::to_string(u.groups.size()) + " groups, this actor expects " +
                                std::to_string(names.size()));
  for (std::size_t g = 0; g < names.size(); ++g) {
    const auto size = std::uint64_t(store.values(store.require_group(names[g])).size());
    if (u.groups[g].name != names[g] || u.groups[g].count != size)
      throw std::invalid_argument("fleet parameters: group " + std::to_string(g) + " is '" + u.groups[g].name + "' with " +
                                  std::to_string(u.groups[g].count) + " values, this actor expects '" + names[g] + "' with " +
                                  std::to_string(size));
  }
}

// Copies a checked update into the store (no allocation).
template <class T>
void apply_policy_update(const ParamUpdate& u, ParamStore<T>& store, const std::vector<std::string>& names) {
  check_policy_update(u, store, names);
  std::size_t at = 0;
  for (const std::string& n : names) {
    VectorX<T>& v = store.values(store.require_group(n));
    std::memcpy(v.data(), u.data + at, sizeof(T) * std::size_t(v.size()));
    at += sizeof(T) * std::size_t(v.size());
  }
}

}  // namespace cider::fleet
