// libFuzzer harness: the .npy reader, from memory (parse_npy) and from a file (read_npy). An
// accepted array must be consistent (element count = product of the shape, data inside the
// input, bool bytes 0 or 1) and must survive a write and a re-read unchanged.
#include "cider/data/npy.hpp"
#include "fuzz_input.hpp"

#include <cstring>

using namespace cider;
namespace fs = std::filesystem;

namespace {

void check_accepted(const NpyArray& a, std::size_t input_size) {
  const std::optional<std::size_t> count = shape_count(a.shape());
  if (!count || *count != a.count()) fuzz::finding("element count differs from the shape " + shape_string(a.shape()));
  if (a.nbytes() + 10 > input_size) fuzz::finding("data of " + std::to_string(a.nbytes()) + " bytes from an input of " + std::to_string(input_size));
  if (a.dtype() == DType::boolean)
    for (std::size_t i = 0; i < a.count(); ++i)
      if (a.data()[i] != 0 && a.data()[i] != 1) fuzz::finding("a bool array holds byte " + std::to_string(int(a.data()[i])));

  const fs::path copy = fuzz::scratch_root() / "copy.npy";
  write_npy(copy, a.dtype(), a.shape(), a.data(), a.nbytes());
  const NpyArray b = read_npy(copy);
  if (b.dtype() != a.dtype() || b.shape() != a.shape() || std::memcmp(a.data(), b.data(), a.nbytes()) != 0)
    fuzz::finding("an accepted array changed through write_npy and read_npy");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<char> bytes(data, data + size);
  try {
    check_accepted(parse_npy(bytes, "input.npy"), size);
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  const fs::path file = fuzz::scratch_root() / "input.npy";
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
  }
  try {
    check_accepted(read_npy(file), size);
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
