// diffusolve/seal.hpp — the integrity seal of dataset and model files.
//
// Every dataset and model file diffusolve writes is an HDF5 file with a 512-byte user block
// (HDF5 skips it; h5py and the HDF5 tools read the file as usual). The user block holds the seal,
// plain text that says what the file is and fingerprints the rest of it:
//
//   diffusolve-seal 1
//   kind dataset                 (or: model)
//   schema_version 1
//   task two_car
//   generator -                  (models: dm, cdm, cvae-lstm)
//   payload_bytes 2667002        (bytes after the seal)
//   payload_sha256 3f5e...       (SHA-256 of those bytes, 64 hex characters)
//
// Readers check the seal before the HDF5 library sees a single byte: a truncated copy, a flipped
// bit, a model given where a dataset is expected, another schema version or another task is
// refused with a message naming the file, and a damaged file can never reach (and crash) the HDF5
// parser. The seal is a checksum, not a signature: it proves the file is intact, not who made it
// (README, "trust model").
//
// Example:
//   ds::Seal s = ds::check_seal("data/two_car/train.h5", "dataset", "dataset", 1);
//   // s.task == "two_car"; throws ds::InvalidInput for a damaged or foreign file
#pragma once

#include <cstdint>
#include <string>

namespace ds {

/// Size of the HDF5 user block holding the seal (HDF5 wants a power of two >= 512).
inline constexpr std::uint64_t kSealBytes = 512;

struct Seal {
  std::string kind;        ///< "dataset" or "model"
  int schema_version = 0;  ///< the file's schema version
  std::string task;        ///< task name ("" = none recorded)
  std::string generator;   ///< models: generator name ("" for datasets)
  std::uint64_t payload_bytes = 0;
  std::string payload_sha256;
};

/// Writes `seal` (kind, schema_version, task, generator) into the first kSealBytes of `path`, an
/// HDF5 file created with a kSealBytes user block (H5Pset_userblock), after hashing the rest of
/// the file. Throws InvalidInput naming `path` when it cannot.
void write_seal(const std::string& path, Seal seal);

/// Reads and verifies the seal of `path`. `what` starts every message ("dataset FILE", "model file
/// FILE"); the file must be of `expected_kind` and `expected_version`. Throws InvalidInput for a
/// missing, short, truncated, extended or corrupt file, a file without a seal (with the command
/// that seals a trusted one), another kind or another schema version.
Seal check_seal(const std::string& path, const std::string& what, const std::string& expected_kind,
                int expected_version);

/// Whether `path` starts with a seal header (true even when the seal would not verify); if so,
/// *kind gets its kind ("" when the header is unreadable). Throws InvalidInput when unreadable.
bool has_seal_header(const std::string& path, std::string* kind);

/// Parses a seal's text (the first kSealBytes of a file). Throws InvalidInput prefixed by `what`.
Seal parse_seal(const std::string& block, const std::string& what);

}  // namespace ds
