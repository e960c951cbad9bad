#pragma once
// Checkpoints: a directory holding manifest.json and one .npy file per named tensor.
//
//   manifest.json: {"format": "cider-checkpoint", "schema_version": 1, "library_version": "0.1.0",
//                   "tensors": [{"name": "params/actor/W0", "file": "params.actor.W0.npy",
//                                "dtype": "float32", "shape": [64, 256], "bytes": 65664,
//                                "checksum": "fnv1a64:<16 hex digits of the file bytes>"}, ...],
//                   "meta": {... the caller's JSON object ...}}
//
// Tensor names are '/'-separated paths. By convention "params/<group>/<tensor>" holds ParamStore
// values (a rows x cols matrix as shape (cols, rows), see npy.hpp) and "optim/<name>/..." an
// optimiser's state (both written and staged by model_checkpoint.hpp); other prefixes ("replay/", "rng/", ...) are free for other state, counters
// can go in "meta" or in 0-d int64 tensors.

#include "cider/data/npy.hpp"
#include "cider/detail/atomic_directory.hpp"
#include "cider/detail/fs.hpp"
#include "cider/detail/hash.hpp"
#include "cider/detail/json.hpp"
#include "cider/version.hpp"

#include <fcntl.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace cider {

class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kCheckpointSchemaVersion = 1;

namespace detail {

inline void validate_tensor_name(const std::string& name) {
  const auto bad = [&](const std::string& why) {
    throw CheckpointError("checkpoint tensor name '" + name + "' is invalid: " + why);
  };
  if (name.empty() || name.size() > 400) bad("expected 1 to 400 characters");
  for (const char c : name)
    if (static_cast<unsigned char>(c) < 32 || c == 127) bad("contains a control character");
  if (name.front() == '/' || name.back() == '/' || name.find("//") != std::string::npos) bad("has an empty '/' segment");
}

// A file name for `name`, readable ('/' becomes '.', other unusual characters '_') and unique
// (case-insensitively) among `taken`.
inline std::string tensor_file_name(const std::string& name, std::set<std::string>& taken) {
  std::string stem;
  for (const char c : name.substr(0, 120)) {
    const bool plain = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
    stem += plain ? c : (c == '/' || c == '.') ? '.' : '_';
  }
  if (stem.front() == '.') stem.insert(stem.begin(), '_');
  for (int n = 1;; ++n) {
    const std::string file = (n == 1 ? stem : stem + "~" + std::to_string(n)) + ".npy";
    std::string key = file;
    for (char& c : key) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (taken.insert(key).second) return file;
  }
}

}  // namespace detail

// Collects named tensors and a JSON "meta" object; commit() writes them to `dir` atomically: into
// a temporary sibling directory, every file fsync'd, then moved into place. An existing checkpoint
// is replaced by an atomic exchange, so `dir` holds the complete old or the complete new one at
// every instant (on a filesystem without RENAME_EXCHANGE the old one is renamed to a sibling
// ".<name>.old-*" first and is complete there for the instant `dir` is absent). It refuses to
// replace anything that is neither a checkpoint nor an empty directory; a failed commit removes
// its temporary directory and leaves `dir` as it was. add() copies the data; add_borrowed() does
// not, and the caller keeps that buffer alive and unchanged until commit(). One writer per target
// at a time; a crash can leave a stale ".<name>.tmp-*" sibling, never a partial `dir`, and the
// next commit to `dir` removes the siblings of writers that no longer run.
class CheckpointWriter {
 public:
  explicit CheckpointWriter(std::filesystem::path dir) : dir_(std::move(dir)) {
    if (dir_.filename().empty()) dir_ = dir_.parent_path();  // "ckpt/" names "ckpt"
  }

  CheckpointWriter& add(const std::string& name, DType dtype, Shape shape, const void* data, std::size_t nbytes) {
    Entry& e = push(name, dtype, std::move(shape), nbytes);
    e.owned.assign(static_cast<const char*>(data), static_cast<const char*>(data) + nbytes);
    return *this;
  }
  CheckpointWriter& add_borrowed(const std::string& name, DType dtype, Shape shape, const void* data, std::size_t nbytes) {
    push(name, dtype, std::move(shape), nbytes).borrowed = static_cast<const char*>(data);
    return *this;
  }
  template <class T>
  CheckpointWriter& add(const std::string& name, Shape shape, const T* data) {
    const std::size_t n = shape_count(shape).value_or(0);
    return add(name, dtype_of<T>(), std::move(shape), data, n * sizeof(T));
  }
  template <class T>
  CheckpointWriter& add_scalar(const std::string& name, T value) {
    return add(name, Shape{}, &value);
  }
  // A rows x cols matrix is stored as shape (cols, rows), the same bytes.
  template <class Derived>
  CheckpointWriter& add_matrix(const std::string& name, const Eigen::DenseBase<Derived>& m) {
    return with_column_major_data(m, [&](const auto* data, Eigen::Index rows, Eigen::Index cols) -> CheckpointWriter& {
      return add(name, Shape{std::size_t(cols), std::size_t(rows)}, data);
    });
  }

  json& meta() { return meta_; }
  bool has(const std::string& name) const { return names_.count(name) != 0; }
  const std::filesystem::path& dir() const { return dir_; }

  void commit() {
    if (committed_) throw std::logic_error("CheckpointWriter: commit() called twice for '" + dir_.string() + "'");
    if (!meta_.is_object())
      throw CheckpointError("checkpoint '" + dir_.string() + "': meta must be a JSON object, found " + meta_.type_name());
    if (dir_.filename().empty()) throw CheckpointError("checkpoint path '" + dir_.string() + "' has no directory name");
    std::filesystem::path tmp;
    try {
      const std::filesystem::path target = std::filesystem::absolute(dir_);
      std::filesystem::create_directories(target.parent_path());
      if (std::filesystem::exists(target) &&
          (!std::filesystem::is_directory(target) || !detail::is_checkpoint_or_empty_directory(target)))
        throw CheckpointError("refusing to replace '" + target.string() +
                              "': it exists and is not a cider checkpoint (no manifest.json) nor an empty directory");
      detail::remove_stale_temporaries(target);
      tmp = detail::create_unique_directory(target.parent_path(), "." + target.filename().string() + ".tmp-");
      json tensors = json::array();
      std::set<std::string> taken;
      for (const Entry& e : entries_) {
        const std::string file = detail::tensor_file_name(e.name, taken);
        const std::string header = encode_npy_header(e.dtype, e.shape);
        const std::string_view data(e.data(), e.nbytes);
        detail::write_file_durable(tmp / file, {header, data});
        tensors.push_back({{"name", e.name},
                           {"file", file},
                           {"dtype", dtype_name(e.dtype)},
                           {"shape", e.shape},
                           {"bytes", header.size() + e.nbytes},
                           {"checksum", detail::checksum_string(detail::Fnv1a64().update(header).update(data).value())}});
      }
      const json manifest = {{"format", "cider-checkpoint"},
                             {"schema_version", kCheckpointSchemaVersion},
                             {"library_version", CIDER_VERSION_STRING},
                             {"tensors", std::move(tensors)},
                             {"meta", meta_}};
      detail::write_file_durable(tmp / "manifest.json", {manifest.dump(2) + "\n"});
      detail::fsync_directory(tmp);
      detail::move_directory_into_place(tmp, target);
    } catch (const std::exception& e) {
      std::error_code ignored;
      if (!tmp.empty()) std::filesystem::remove_all(tmp, ignored);
      if (dynamic_cast<const CheckpointError*>(&e)) throw;
      throw CheckpointError("checkpoint '" + dir_.string() + "': cannot write: " + e.what());
    }
    committed_ = true;
  }

 private:
  struct Entry {
    std::string name;
    DType dtype;
    Shape shape;
    std::size_t nbytes;
    std::vector<char> owned;
    const char* borrowed = nullptr;
    const char* data() const { return borrowed ? borrowed : owned.data(); }
  };

  Entry& push(const std::string& name, DType dtype, Shape shape, std::size_t nbytes) {
    detail::validate_tensor_name(name);
    if (has(name)) throw CheckpointError("checkpoint '" + dir_.string() + "': tensor '" + name + "' added twice");
    const std::optional<std::size_t> count = shape_count(shape);
    if (!count || *count > std::numeric_limits<std::size_t>::max() / dtype_size(dtype) || *count * dtype_size(dtype) != nbytes)
      throw CheckpointError("checkpoint '" + dir_.string() + "': tensor '" + name + "': shape " + shape_string(shape) + " " +
                            dtype_name(dtype) + " does not match the " + std::to_string(nbytes) + " bytes given");
    names_.insert(name);
    entries_.push_back(Entry{name, dtype, std::move(shape), nbytes, {}, nullptr});
    return entries_.back();
  }

  std::filesystem::path dir_;
  std::vector<Entry> entries_;
  std::set<std::string> names_;
  json meta_ = json::object();
  bool committed_ = false;
};

// Reads a whole checkpoint and validates it on construction: the manifest (format, schema
// version, every entry's fields, unique names and files) and, for every tensor, its file's size,
// checksum, .npy header, dtype and shape against the manifest. Failures throw CheckpointError
// naming the checkpoint, the file or tensor, and expected vs found. Once constructed, every tensor
// is in memory and nothing below can fail for I/O reasons.
class CheckpointReader {
 public:
  explicit CheckpointReader(std::filesystem::path dir) : dir_(std::move(dir)) {
    if (!std::filesystem::is_directory(dir_)) fail("no such checkpoint directory");
    try {
      load();
    } catch (const CheckpointError&) {
      throw;
    } catch (const std::exception& e) {
      fail(e.what());
    }
  }

  const std::filesystem::path& dir() const { return dir_; }
  const json& manifest() const { return manifest_; }
  const json& meta() const { return manifest_.at("meta"); }
  std::string library_version() const { return manifest_.at("library_version").get<std::string>(); }
  const std::vector<std::string>& names() const { return names_; }
  bool has(const std::string& name) const { return tensors_.count(name) != 0; }

  // Names equal to `prefix` or starting with `prefix` + "/".
  std::vector<std::string> names_under(const std::string& prefix) const {
    std::vector<std::string> out;
    for (const std::string& n : names_)
      if (n == prefix || (n.size() > prefix.size() && n.compare(0, prefix.size(), prefix) == 0 && n[prefix.size()] == '/'))
        out.push_back(n);
    return out;
  }

  const NpyArray& tensor(const std::string& name) const {
    const auto it = tensors_.find(name);
    if (it == tensors_.end()) fail("has no tensor '" + name + "'");
    return it->second;
  }

  // Copies tensor `name` into dst after checking it has dtype_of<T>() and shape `expected`;
  // `owner` names the destination in errors (e.g. "the model").
  template <class T>
  void copy_to(const std::string& name, const Shape& expected, T* dst, const std::string& owner = "the caller") const {
    check_tensor<T>(name, expected, owner).copy_to(dst);
  }
  // Tensor `name` after checking it has dtype_of<T>() and shape `expected`.
  template <class T>
  const NpyArray& check_tensor(const std::string& name, const Shape& expected, const std::string& owner = "the caller") const {
    const std::string wanted = shape_string(expected) + " " + dtype_name(dtype_of<T>());
    const auto it = tensors_.find(name);
    if (it == tensors_.end()) fail("missing tensor '" + name + "': " + owner + " expects " + wanted + ", the checkpoint has none");
    const NpyArray& a = it->second;
    if (a.dtype() != dtype_of<T>() || a.shape() != expected)
      fail("tensor '" + name + "': " + owner + " expects " + wanted + ", the checkpoint has " + shape_string(a.shape()) + " " +
           dtype_name(a.dtype()));
    return a;
  }

  template <class T>
  T scalar(const std::string& name, const std::string& owner = "the caller") const {
    T value{};
    copy_to(name, Shape{}, &value, owner);
    return value;
  }

  template <class T>
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> matrix(const std::string& name) const {
    try {
      return to_matrix<T>(tensor(name));
    } catch (const NpyError& e) {
      fail(std::string("tensor '") + name + "': " + e.what());
    }
  }

  // FNV-1a 64 over the names, dtypes, shapes and file checksums of the tensors under `prefix`
  // (all tensors if empty), independent of meta and of the order of the manifest.
  std::uint64_t content_hash(const std::string& prefix = "") const {
    detail::Fnv1a64 h;
    for (const std::string& name : prefix.empty() ? sorted(names_) : sorted(names_under(prefix))) {
      const NpyArray& a = tensors_.at(name);
      h.update(name).update("\0", 1).update(dtype_name(a.dtype())).update(shape_string(a.shape()));
      h.update(checksums_.at(name)).update("\0", 1);
    }
    return h.value();
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw CheckpointError("checkpoint '" + dir_.string() + "': " + what);
  }
  // Runs `check`, a live object's own check of restored values, and reports the
  // std::invalid_argument it throws as a failure of this checkpoint, naming `owner`.
  template <class Check>
  void check_restored(const std::string& owner, Check&& check) const {
    try {
      check();
    } catch (const std::invalid_argument& e) {
      fail(owner + ": " + e.what());
    }
  }

 private:
  static std::vector<std::string> sorted(std::vector<std::string> v) {
    std::sort(v.begin(), v.end());
    return v;
  }

  Shape shape_field(const json& entry, const std::string& at) const {
    const json& j = json_member(entry, "shape", at);
    const bool ok = j.is_array() && j.size() <= 64 &&
                    std::all_of(j.begin(), j.end(), [](const json& d) { return d.is_number_unsigned(); });
    if (!ok) fail(at + ": field 'shape': expected an array of at most 64 non-negative integers, found " + j.dump());
    return j.get<Shape>();
  }

  void load() {
    const std::string where = "manifest.json";
    manifest_ = read_json_file(dir_ / "manifest.json");
    if (!manifest_.is_object()) fail(where + ": expected a JSON object, found " + manifest_.type_name());
    if (const std::string format = json_get<std::string>(manifest_, "format", where); format != "cider-checkpoint")
      fail(where + ": field 'format': expected \"cider-checkpoint\", found \"" + format + "\"");
    if (const int v = json_get<int>(manifest_, "schema_version", where); v != kCheckpointSchemaVersion)
      fail(where + ": field 'schema_version': expected " + std::to_string(kCheckpointSchemaVersion) + ", found " +
           std::to_string(v) + (v > kCheckpointSchemaVersion ? " (written by a newer cider)" : ""));
    json_get<std::string>(manifest_, "library_version", where);
    if (!json_member(manifest_, "meta", where).is_object()) fail(where + ": field 'meta': expected a JSON object");
    const json& entries = json_member(manifest_, "tensors", where);
    if (!entries.is_array()) fail(where + ": field 'tensors': expected an array, found " + entries.type_name());

    std::set<std::string> files;
    for (std::size_t i = 0; i < entries.size(); ++i) {
      const std::string at = where + ": tensors[" + std::to_string(i) + "]";
      const json& e = entries[i];
      const std::string name = json_get<std::string>(e, "name", at);
      const std::string file = json_get<std::string>(e, "file", at);
      const std::string dtype_str = json_get<std::string>(e, "dtype", at);
      const Shape shape = shape_field(e, at);
      const std::size_t bytes = json_get<std::size_t>(e, "bytes", at);
      const std::string checksum = json_get<std::string>(e, "checksum", at);
      if (tensors_.count(name)) fail(at + ": tensor name '" + name + "' appears twice");
      const bool npy = file.size() > 4 && file.compare(file.size() - 4, 4, ".npy") == 0;
      if (!npy || file.find('/') != std::string::npos || file.front() == '.' || !files.insert(file).second)
        fail(at + ": field 'file': expected a unique plain .npy file name inside the checkpoint, found \"" + file + "\"");
      const std::optional<DType> dtype = dtype_from_name(dtype_str);
      if (!dtype) fail(at + ": field 'dtype': expected float32, float64, uint8, int32, int64 or bool, found \"" + dtype_str + "\"");

      const detail::RegularFileReader reader(dir_ / file);
      if (reader.size() != bytes)
        fail("file '" + file + "' (tensor '" + name + "'): size: expected " + std::to_string(bytes) + " bytes, found " +
             std::to_string(reader.size()) + (reader.size() < bytes ? " (truncated)" : ""));
      std::vector<char> content = reader.read_all();
      const std::string found = detail::checksum_string(detail::Fnv1a64().update(content.data(), content.size()).value());
      if (found != checksum)
        fail("file '" + file + "' (tensor '" + name + "'): checksum: expected " + checksum + ", found " + found +
             " (the file is corrupt)");
      NpyArray a = parse_npy(std::move(content), (dir_ / file).string());
      if (a.dtype() != *dtype || a.shape() != shape)
        fail("file '" + file + "' (tensor '" + name + "'): the manifest says " + shape_string(shape) + " " + dtype_str +
             ", the file holds " + shape_string(a.shape()) + " " + dtype_name(a.dtype()));
      names_.push_back(name);
      checksums_.emplace(name, checksum);
      tensors_.emplace(name, std::move(a));
    }
  }

  std::filesystem::path dir_;
  json manifest_;
  std::vector<std::string> names_;
  std::map<std::string, NpyArray> tensors_;
  std::map<std::string, std::string> checksums_;
};

// Loads several targets from one checkpoint all-or-nothing. Each part is staged first: checked
// against the checkpoint and copied aside without touching its target (stage_params and stage_adam
// in model_checkpoint.hpp, ReplayBuffer::stage_restore, or a caller's own check); commit() then
// applies every staged part. If a staging step throws, or commit() is never called, no target
// changes.
class CheckpointRestore {
 public:
  explicit CheckpointRestore(const CheckpointReader& reader) : reader_(reader) {}

  const CheckpointReader& reader() const { return reader_; }

  // Registers the apply step of a staged part; it runs in commit() and must not throw.
  CheckpointRestore& on_commit(std::function<void()> apply) {
    if (committed_) throw std::logic_error("CheckpointRestore: staging after commit()");
    apply_.push_back(std::move(apply));
    return *this;
  }

  void commit() {
    if (committed_) throw std::logic_error("CheckpointRestore: commit() called twice");
    committed_ = true;
    for (auto& apply : apply_) apply();
  }

 private:
  const CheckpointReader& reader_;
  std::vector<std::function<void()>> apply_;
  bool committed_ = false;
};

}  // namespace cider
