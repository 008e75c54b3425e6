// diffusolve/files.hpp — atomic file replacement, shared by everything that writes results, and
// the one existence check of a path.
//
// A reader (or a process killed mid-write) only ever sees the old or the new complete file:
// write to a temporary name in the same directory, flush it to disk, rename it over the target.
//
// Example:
//   ds::write_text_atomic("out/summary.json", summary.dump(2));
//   // or, for files written by another library (HDF5):
//   write_hdf5(path + ".tmp-123"); ds::replace_file(path + ".tmp-123", path);
#pragma once

#include <string>

namespace ds {

/// fsyncs `tmp`, then renames it over `path`. On failure removes `tmp` and throws InvalidInput
/// naming `path`.
void replace_file(const std::string& tmp, const std::string& path);

/// Writes `text` to `path` atomically (temporary file + replace_file).
void write_text_atomic(const std::string& path, const std::string& text);

/// True when `path` names an existing file or directory; false when it does not or cannot be
/// examined (no permission, a dangling link), never throws. Example: if (!ds::file_exists(p)) ...
bool file_exists(const std::string& path);

}  // namespace ds
