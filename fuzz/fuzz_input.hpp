#pragma once
// What the harnesses share: turning a fuzzer input into files on disk, and the contract every
// loader keeps. The loaders read directories of files, so an input is a "bundle": an optional
// mode byte, then sections "@@ <file name>\n<content>" (a section's content runs to the next
// "\n@@ " or the end). Mode byte 'F' first re-computes every manifest entry's "bytes" and
// "checksum" from the bundled files, so that mutations reach the checks behind the checksums
// (the .npy parser, the shapes, the restored values) instead of all stopping at the checksum;
// any other first byte leaves the files as they are.
//
// A loader may refuse an input only with std::runtime_error or std::invalid_argument (and their
// subclasses CheckpointError, NpyError), as docs/reliability.md states. Anything else (a JSON
// library exception, std::bad_alloc, std::out_of_range, a crash, a sanitizer report, a hang) is a
// finding: the harnesses let it escape, and libFuzzer reports it with the input.

#include "cider/data/checkpoint.hpp"

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <string_view>

namespace cider::fuzz {

namespace fs = std::filesystem;

// A directory of this process under $TMPDIR, else /dev/shm (memory, no disk writes), else /tmp.
inline const fs::path& scratch_root() {
  static const fs::path root = [] {
    const char* tmp = std::getenv("TMPDIR");
    const fs::path base = tmp && *tmp ? fs::path(tmp) : fs::is_directory("/dev/shm") ? fs::path("/dev/shm") : fs::path("/tmp");
    return detail::create_unique_directory(base, "cider-fuzz-");
  }();
  static const bool cleanup = (std::atexit([] {
                                 std::error_code ignored;
                                 fs::remove_all(scratch_root(), ignored);
                               }),
                               true);
  (void)cleanup;
  return root;
}

// An empty directory `name` inside the scratch root.
inline fs::path fresh_directory(const std::string& name) {
  const fs::path dir = scratch_root() / name;
  std::error_code ignored;
  fs::remove_all(dir, ignored);
  fs::create_directories(dir);
  return dir;
}

// A file name the bundle may create: plain, short, not "." or "..".
inline bool usable_name(std::string_view name) {
  if (name.empty() || name.size() > 64 || name == "." || name == "..") return false;
  for (const char c : name)
    if (c == '/' || c == '\0' || c == '\n') return false;
  return true;
}

// The sections of a bundle, by file name (a later section with the same name wins).
inline std::map<std::string, std::string> parse_bundle(std::string_view text) {
  std::map<std::string, std::string> files;
  const std::string_view marker = "@@ ";
  std::size_t at = text.rfind(marker, 0) == 0 ? 0 : text.find("\n@@ ");
  if (at == std::string_view::npos) return files;
  if (at != 0) ++at;  // skip the newline before the first marker
  while (at < text.size()) {
    const std::size_t name_begin = at + marker.size();
    const std::size_t name_end = text.find('\n', name_begin);
    if (name_end == std::string_view::npos) break;
    const std::size_t next = text.find("\n@@ ", name_end);
    const std::size_t content_end = next == std::string_view::npos ? text.size() : next;
    const std::string_view name = text.substr(name_begin, name_end - name_begin);
    if (usable_name(name)) files[std::string(name)] = std::string(text.substr(name_end + 1, content_end - name_end - 1));
    if (next == std::string_view::npos) break;
    at = next + 1;
  }
  return files;
}

// The inverse of parse_bundle, for the seed generator: mode byte, then the sections.
inline std::string make_bundle(const fs::path& dir, char mode = 'F') {
  std::string out(1, mode);
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::vector<char> bytes = detail::read_binary_file(entry.path());
    if (out.size() > 1) out += '\n';  // ends the previous section's content; parse_bundle drops it
    out += "@@ " + entry.path().filename().string() + "\n";
    out.append(bytes.data(), bytes.size());
  }
  return out;
}

// Re-computes "bytes" and "checksum" of every manifest entry whose file is in the bundle. A
// manifest that does not parse, or entries of the wrong shape, are left as they are.
inline void fix_manifest(std::map<std::string, std::string>& files) {
  const auto it = files.find("manifest.json");
  if (it == files.end()) return;
  json manifest;
  try {
    manifest = json::parse(it->second);
  } catch (const json::exception&) {
    return;
  }
  if (!manifest.is_object() || !manifest.contains("tensors") || !manifest["tensors"].is_array()) return;
  for (json& entry : manifest["tensors"]) {
    if (!entry.is_object() || !entry.contains("file") || !entry["file"].is_string()) continue;
    const auto file = files.find(entry["file"].get<std::string>());
    if (file == files.end()) continue;
    entry["bytes"] = file->second.size();
    entry["checksum"] = detail::checksum_string(detail::Fnv1a64().update(file->second.data(), file->second.size()).value());
  }
  it->second = manifest.dump(2);
}

// Writes the bundle `data` into a fresh directory `name` and returns its path.
inline fs::path unpack(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const fs::path dir = fresh_directory(name);
  if (size == 0) return dir;
  const bool fix = data[0] == 'F';
  std::map<std::string, std::string> files = parse_bundle(std::string_view(reinterpret_cast<const char*>(data) + 1, size - 1));
  if (fix) fix_manifest(files);
  for (const auto& [file, content] : files) {
    std::ofstream out(dir / file, std::ios::binary);
    out.write(content.data(), std::streamsize(content.size()));
    if (!out) throw std::logic_error("fuzz: cannot write the scratch file " + (dir / file).string());
  }
  return dir;
}

// Stops the run with a message: a broken invariant is a finding like a crash.
[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "FINDING: %s\n", what.c_str());
  std::abort();
}

}  // namespace cider::fuzz
