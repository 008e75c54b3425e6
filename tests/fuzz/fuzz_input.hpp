// Fuzz harness helper: the loaders read files, so each input is written to one scratch file in
// /dev/shm (memory) first. Only ds::InvalidInput may come out of a loader: anything else (another
// exception type, a crash, a sanitizer report, a hang) is a bug that libFuzzer reports.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace fuzz {

inline const std::string& scratch_path() {
  static const std::string p = "/dev/shm/ds_fuzz_" + std::to_string(::getpid()) + ".bin";
  return p;
}

inline const std::string& write_input(const std::uint8_t* data, std::size_t size) {
  const std::string& p = scratch_path();
  std::FILE* f = std::fopen(p.c_str(), "wb");
  if (f == nullptr) __builtin_trap();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) __builtin_trap();
  std::fclose(f);
  return p;
}

}  // namespace fuzz
