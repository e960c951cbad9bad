#pragma once
// FNV-1a, 64 bit: the checksum of checkpoint and archive files and the identity of a teacher's
// parameters. Not cryptographic: it detects damage, not tampering.

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

namespace cider {
namespace detail {

class Fnv1a64 {
 public:
  Fnv1a64& update(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) hash_ = (hash_ ^ p[i]) * 0x100000001b3ULL;
    return *this;
  }
  Fnv1a64& update(std::string_view s) { return update(s.data(), s.size()); }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ULL;
};

inline std::string checksum_string(std::uint64_t hash) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

}  // namespace detail
}  // namespace cider
