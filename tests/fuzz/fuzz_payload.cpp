// libFuzzer target past the seal: the input is the HDF5 part of a dataset or model file (a whole
// sealed file is cut to that part), which the harness seals before reading it. This fuzzes the
// HDF5 library and diffusolve's schema checks behind the seal, i.e. a file crafted on purpose
// (README, "trust model"): not part of the bounded CI run, see tests/fuzz/README.md.
#include <cstring>

#include "diffusolve/dataset.hpp"
#include "diffusolve/model_file.hpp"
#include "diffusolve/seal.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size >= ds::kSealBytes && std::memcmp(data, "diffusolve-seal", 15) == 0) {
    data += ds::kSealBytes;
    size -= ds::kSealBytes;
  }
  std::string bytes(ds::kSealBytes, '\0');
  bytes.append(reinterpret_cast<const char*>(data), size);
  const std::string& path =
      fuzz::write_input(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  const bool model = size % 2 == 1;
  try {
    ds::write_seal(path, ds::Seal{model ? "model" : "dataset", 1, "toy", model ? "dm" : "", 0, ""});
    if (model)
      (void)ds::read_model_file(path);
    else
      (void)ds::read_dataset(path);
  } catch (const ds::InvalidInput&) {
  }
  return 0;
}
