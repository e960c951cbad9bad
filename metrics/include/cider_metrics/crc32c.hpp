#pragma once
// CRC-32C (Castagnoli: reflected polynomial 0x82F63B78, initial value and final xor 0xFFFFFFFF),
// one byte per step through a 256-entry table built at compile time, and the masked form that
// TensorBoard's record framing stores. Check value: crc32c("123456789") == 0xE3069283.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace cider::metrics {

namespace detail {
constexpr std::array<std::uint32_t, 256> crc32c_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t byte = 0; byte < 256; ++byte) {
    std::uint32_t r = byte;
    for (int bit = 0; bit < 8; ++bit) r = (r & 1u) ? (r >> 1) ^ 0x82F63B78u : r >> 1;
    table[byte] = r;
  }
  return table;
}
inline constexpr std::array<std::uint32_t, 256> kCrc32cTable = crc32c_table();
}  // namespace detail

// The CRC-32C of n bytes; `previous` continues an earlier call's result over more bytes.
inline std::uint32_t crc32c(const void* data, std::size_t n, std::uint32_t previous = 0) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t r = ~previous;
  for (std::size_t i = 0; i < n; ++i) r = detail::kCrc32cTable[(r ^ p[i]) & 0xFFu] ^ (r >> 8);
  return ~r;
}
inline std::uint32_t crc32c(std::string_view bytes) { return crc32c(bytes.data(), bytes.size()); }

// TensorBoard's mask over a CRC (rotate right by 15 bits, add a constant), so that a CRC stored
// next to the bytes it covers does not look like data to another CRC.
constexpr std::uint32_t mask_crc(std::uint32_t crc) {
  return static_cast<std::uint32_t>(((crc >> 15) | (crc << 17)) + 0xA282EAD8u);
}
inline std::uint32_t masked_crc32c(const void* data, std::size_t n) { return mask_crc(crc32c(data, n)); }

}  // namespace cider::metrics
