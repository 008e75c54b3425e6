// libFuzzer target: recovering a collection journal (dsrun collect's resume state) from
// arbitrary bytes: complete records are recovered, a torn tail is cut, anything else is refused.
#include "diffusolve/journal.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = fuzz::write_input(data, size);
  try {
    std::vector<ds::Attempt> recovered;
    ds::AttemptJournal j(path, "fuzz-key", 2, &recovered);
    for (const auto& a : recovered)
      if (a.x.size() != 2) __builtin_trap();
  } catch (const ds::InvalidInput&) {
  }
  return 0;
}
