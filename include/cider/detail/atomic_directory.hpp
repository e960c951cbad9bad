#pragma once
// Replacing a directory as a whole: a complete staged directory takes the target's place in one
// step (Linux renameat2 RENAME_EXCHANGE where the filesystem has it), so the target is the old or
// the new directory at every instant.

#include "cider/detail/fs.hpp"

#include <fcntl.h>

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

namespace cider {
namespace detail {

inline bool is_checkpoint_or_empty_directory(const std::filesystem::path& dir) {
  return std::filesystem::exists(dir / "manifest.json") || std::filesystem::is_empty(dir);
}

// Moves the complete directory `staged` to `target`, swapping out an existing target with one
// renameat2(RENAME_EXCHANGE), or, where that is unsupported, renaming it to a sibling first.
inline void move_directory_into_place(const std::filesystem::path& staged, const std::filesystem::path& target) {
  const std::filesystem::path parent = target.parent_path();
  std::error_code ignored;
  write_fault_point(target, "rename");
  if (!std::filesystem::exists(target)) {
    if (std::rename(staged.c_str(), target.c_str()) != 0)
      throw_os_error("cannot rename '" + staged.string() + "' to", target, errno);
    fsync_directory(parent);
    return;
  }
#if defined(__linux__) && defined(RENAME_EXCHANGE) && !defined(CIDER_NO_RENAME_EXCHANGE)
  if (::renameat2(AT_FDCWD, staged.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0) {
    fsync_directory(parent);
    write_crash_point();
    std::filesystem::remove_all(staged, ignored);  // now the old checkpoint
    return;
  }
  if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP)
    throw_os_error("cannot exchange '" + staged.string() + "' with", target, errno);
#endif
  const std::filesystem::path old = parent / ("." + target.filename().string() + ".old-" + unique_suffix());
  if (std::rename(target.c_str(), old.c_str()) != 0) throw_os_error("cannot move aside", target, errno);
  if (std::rename(staged.c_str(), target.c_str()) != 0) {
    const int err = errno;
    std::rename(old.c_str(), target.c_str());
    throw_os_error("cannot rename '" + staged.string() + "' to", target, err);
  }
  fsync_directory(parent);
  std::filesystem::remove_all(old, ignored);
}

}  // namespace detail
}  // namespace cider
