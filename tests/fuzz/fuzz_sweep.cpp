// libFuzzer target: sweep files (TOML and JSON) through the experiment library's sweep parser.
#include "diffusolve/experiment/sweep.hpp"
#include "diffusolve/types.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (const char* format : {"toml", "json"}) {
    try {
      const ds::Sweep s = ds::parse_sweep_text(text, format, "fuzz.sweep");
      if (s.samples < 1 || s.seeds < 1 || s.tasks.empty()) __builtin_trap();
      (void)s.to_json().dump();
    } catch (const ds::InvalidInput&) {
    }
  }
  return 0;
}
