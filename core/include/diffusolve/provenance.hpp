// diffusolve/provenance.hpp — what every result carries: versions, git revision, machine, hashes.
//
// Example:
//   std::string h = ds::sha256_file("plugins/libtwo_car.so");   // 64 hex characters
//   ds::MachineInfo m = ds::machine_info();                     // host, cores, CPU model
#pragma once

#include <string>

namespace ds {

/// diffusolve version ("0.1.0").
std::string version();
/// Git revision of the source tree libds_core was built from ("unknown" outside git).
std::string git_revision();

struct MachineInfo {
  std::string hostname;
  std::string cpu_model;
  int cores = 0;
  double memory_gib = 0.0;
  std::string os;
};
MachineInfo machine_info();

/// Current time, UTC, ISO 8601.
std::string utc_timestamp();

/// SHA-256 of a byte string / a file, lower-case hex. sha256_file throws std::runtime_error
/// naming the file when it cannot be read.
std::string sha256_hex(const std::string& bytes);
std::string sha256_file(const std::string& path);
/// SHA-256 of the bytes of `path` from byte `offset` to the end (integrity seals, seal.hpp).
std::string sha256_file(const std::string& path, unsigned long long offset);

}  // namespace ds
