// libFuzzer target: ds::read_dataset and ds::read_dataset_info on arbitrary bytes.
#include "diffusolve/dataset.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = fuzz::write_input(data, size);
  try {
    const ds::Dataset d = ds::read_dataset(path, size % 2 ? "toy" : "");
    for (const auto& a : d.attempts)  // what was read must be consistent
      if (a.x.size() != d.info.num_variables || a.condition < 0 ||
          static_cast<std::size_t>(a.condition) >= d.conditions.size())
        __builtin_trap();
  } catch (const ds::InvalidInput&) {
  }
  try {
    (void)ds::read_dataset_info(path);
  } catch (const ds::InvalidInput&) {
  }
  return 0;
}
