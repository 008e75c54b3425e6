// diffusolve/guess_file.hpp — initial guesses written by any program (the `file` generator).
//
// A guess file is a plain HDF5 file with two datasets: `x0` (N x n, float64 or float32), the
// guesses, and `y` (N x k, or N for k = 1), the condition each guess was made for. No schema
// attribute and no seal are needed: h5py writes one in three lines,
//   import h5py
//   with h5py.File("G.h5", "w") as f:
//       f["x0"] = guesses       # N x n
//       f["y"] = conditions     # N x k, row i is the condition of guess i
// Tasks without conditions (k = 0) need no `y`.
//
// Example:
//   ds::GuessFile g = ds::read_guess_file("G.h5", task.num_variables(), task.num_conditions());
//   std::vector<Eigen::Index> rows = g.rows_for(y);   // the rows made for y, in file order
#pragma once

#include <string>
#include <vector>

#include "diffusolve/types.hpp"

namespace ds {

struct GuessFile {
  std::string path;
  Mat x0;  ///< N x n
  Mat y;   ///< N x k (N x 0 for k = 0)
  /// Rows whose y equals `cond` entry by entry within 1e-9 relative
  /// (|a - b| <= 1e-9 max(1, |a|, |b|)), in file order.
  std::vector<Eigen::Index> rows_for(const Vec& cond) const;
};

/// Reads x0 and y. Throws InvalidInput naming the file and what was expected for a missing or
/// unreadable file, a missing dataset, wrong dimensions (x0 must have n columns, y k columns and
/// as many rows as x0) or non-finite values.
GuessFile read_guess_file(const std::string& path, int n, int k);

}  // namespace ds
