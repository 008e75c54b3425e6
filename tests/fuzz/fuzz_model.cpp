// libFuzzer target: ds::read_model_file on arbitrary bytes.
#include <numeric>

#include "diffusolve/model_file.hpp"
#include "diffusolve/types.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = fuzz::write_input(data, size);
  try {
    const ds::ModelFile m = ds::read_model_file(path, size % 3 ? "dm" : "", size % 2 ? "toy" : "");
    for (const auto& a : m.arrays) {  // every array must hold exactly its shape's values
      const auto n =
          std::accumulate(a.shape.begin(), a.shape.end(), std::int64_t{1}, std::multiplies<>());
      if (n != static_cast<std::int64_t>(a.data.size())) __builtin_trap();
    }
  } catch (const ds::InvalidInput&) {
  }
  return 0;
}
