// libFuzzer target: sweep files (TOML and JSON) through dsrun's sweep parser.
#include "diffusolve/types.hpp"
#include "fuzz_input.hpp"
#include "sweep.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (const char* format : {"toml", "json"}) {
    try {
      const dsrun::Sweep s = dsrun::parse_sweep_text(text, format, "fuzz.sweep");
      if (s.samples < 1 || s.seeds < 1 || s.tasks.empty()) __builtin_trap();
      (void)s.to_json().dump();
    } catch (const ds::InvalidInput&) {
    }
  }
  return 0;
}
