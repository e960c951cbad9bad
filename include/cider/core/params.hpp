#pragma once
// Parameters in named groups. Each group owns one contiguous value buffer and one gradient buffer
// of the same length, so optimisers and Polyak averaging are single vector operations. Tensors are
// addressed by ParamRef (group + offset + shape), which stays valid while the group grows.

#include <Eigen/Core>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

template <class T>
using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
template <class T>
using VectorX = Eigen::Matrix<T, Eigen::Dynamic, 1>;

struct ParamRef {
  int group = -1;
  Eigen::Index offset = 0;
  Eigen::Index rows = 0;
  Eigen::Index cols = 0;
  Eigen::Index size() const { return rows * cols; }
};

// A set of at most 64 groups, used by tapes and optimisers to say which groups take gradients.
class GroupMask {
 public:
  GroupMask() = default;
  static GroupMask all() { return GroupMask(~std::uint64_t{0}); }
  GroupMask& allow(int group) { bits_ |= bit(group); return *this; }
  GroupMask& block(int group) { bits_ &= ~bit(group); return *this; }
  bool allows(int group) const { return group >= 0 && group < 64 && (bits_ & bit(group)); }
  bool operator==(const GroupMask& o) const { return bits_ == o.bits_; }
  bool operator!=(const GroupMask& o) const { return bits_ != o.bits_; }
  std::uint64_t bits() const { return bits_; }

 private:
  explicit GroupMask(std::uint64_t b) : bits_(b) {}
  static std::uint64_t bit(int group) {
    if (group < 0 || group >= 64) throw std::out_of_range("GroupMask: group index " + std::to_string(group) + " not in [0, 64)");
    return std::uint64_t{1} << group;
  }
  std::uint64_t bits_ = 0;
};

template <class T>
class ParamStore {
 public:
  struct Tensor {
    std::string name;
    Eigen::Index offset;
    Eigen::Index rows;
    Eigen::Index cols;
  };
  struct Group {
    std::string name;
    VectorX<T> values;
    VectorX<T> grads;
    std::vector<Tensor> tensors;
  };

  static constexpr int kMaxGroups = 64;

  // Index of the group with this name, created empty if absent.
  int group(const std::string& name) {
    if (const int g = find_group(name); g >= 0) return g;
    if (static_cast<int>(groups_.size()) >= kMaxGroups) throw std::length_error("ParamStore: more than 64 groups");
    if (name.empty()) throw std::invalid_argument("ParamStore: empty group name");
    groups_.push_back(Group{name, {}, {}, {}});
    return static_cast<int>(groups_.size()) - 1;
  }
  int find_group(const std::string& name) const {
    for (std::size_t g = 0; g < groups_.size(); ++g)
      if (groups_[g].name == name) return static_cast<int>(g);
    return -1;
  }
  int require_group(const std::string& name) const {
    const int g = find_group(name);
    if (g < 0) throw std::out_of_range("ParamStore: no group named '" + name + "'");
    return g;
  }

  // Appends a zero-initialised rows x cols tensor to the group; names are unique within a group.
  ParamRef add(const std::string& group_name, const std::string& tensor_name, Eigen::Index rows, Eigen::Index cols) {
    if (rows <= 0 || cols <= 0)
      throw std::invalid_argument("ParamStore: tensor '" + tensor_name + "' has shape " + std::to_string(rows) + "x" +
                                  std::to_string(cols));
    const int g = group(group_name);
    Group& grp = groups_[g];
    for (const Tensor& t : grp.tensors)
      if (t.name == tensor_name)
        throw std::invalid_argument("ParamStore: group '" + group_name + "' already has a tensor '" + tensor_name + "'");
    const Eigen::Index offset = grp.values.size();
    grp.values.conservativeResize(offset + rows * cols);
    grp.grads.conservativeResize(offset + rows * cols);
    grp.values.tail(rows * cols).setZero();
    grp.grads.tail(rows * cols).setZero();
    grp.tensors.push_back(Tensor{tensor_name, offset, rows, cols});
    return ParamRef{g, offset, rows, cols};
  }

  Eigen::Map<Matrix<T>> value(const ParamRef& r) { return {groups_.at(r.group).values.data() + r.offset, r.rows, r.cols}; }
  Eigen::Map<const Matrix<T>> value(const ParamRef& r) const {
    return {groups_.at(r.group).values.data() + r.offset, r.rows, r.cols};
  }
  Eigen::Map<Matrix<T>> grad(const ParamRef& r) { return {groups_.at(r.group).grads.data() + r.offset, r.rows, r.cols}; }
  Eigen::Map<const Matrix<T>> grad(const ParamRef& r) const {
    return {groups_.at(r.group).grads.data() + r.offset, r.rows, r.cols};
  }

  VectorX<T>& values(int g) { return groups_.at(g).values; }
  const VectorX<T>& values(int g) const { return groups_.at(g).values; }
  VectorX<T>& grads(int g) { return groups_.at(g).grads; }
  const VectorX<T>& grads(int g) const { return groups_.at(g).grads; }

  void zero_grad(int g) { groups_.at(g).grads.setZero(); }
  void zero_grad(GroupMask mask) {
    for (int g = 0; g < num_groups(); ++g)
      if (mask.allows(g)) zero_grad(g);
  }

  // Copies values between two groups of identical layout (e.g. online network -> target network).
  void copy_values(int from, int to) {
    require_same_layout(from, to);
    groups_[to].values = groups_[from].values;
  }
  void require_same_layout(int a, int b) const {
    const Group& ga = groups_.at(a);
    const Group& gb = groups_.at(b);
    bool same = ga.tensors.size() == gb.tensors.size();
    for (std::size_t i = 0; same && i < ga.tensors.size(); ++i)
      same = ga.tensors[i].rows == gb.tensors[i].rows && ga.tensors[i].cols == gb.tensors[i].cols;
    if (!same) throw std::invalid_argument("ParamStore: groups '" + ga.name + "' and '" + gb.name + "' differ in layout");
  }

  int num_groups() const { return static_cast<int>(groups_.size()); }
  const Group& group_at(int g) const { return groups_.at(g); }
  Group& group_at(int g) { return groups_.at(g); }
  Eigen::Index num_values() const {
    Eigen::Index n = 0;
    for (const Group& g : groups_) n += g.values.size();
    return n;
  }

  GroupMask mask_of(const std::vector<std::string>& names) const {
    GroupMask m;
    for (const std::string& n : names) m.allow(require_group(n));
    return m;
  }

 private:
  std::vector<Group> groups_;
};

}  // namespace cider
