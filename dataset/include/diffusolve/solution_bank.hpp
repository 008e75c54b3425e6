// diffusolve/solution_bank.hpp — a task's bank of verified solutions (a dataset from
// `dsrun collect` / `dsrun data filter`, by default the shipped <task>/train.h5), and the
// nearest-neighbour lookup in it: the verified solutions of the bank's conditions nearest to y.
//
// The generators optimal-uniform and nearest draw their guesses from a bank; dm and cdm start
// their sampling from its nearest solutions under `start=nearest`.
//
// Distance between conditions: Euclidean on y scaled to [0, 1] over the bank's condition box (a
// condition entry with an empty range is left unscaled). NearestSolutions::draw(y, count, pool,
// seed) takes max(count, pool) verified solutions of the conditions nearest to y, nearest
// first, each condition's solutions whole and the last condition's a seeded subset when they do
// not all fit, and returns `count` of them drawn without replacement in a seeded order (rows
// repeat, in that order, when the whole bank holds fewer than `count`).
//
// Example:
//   ds::SolutionBank bank = ds::open_solution_bank(task, "", "nearest");  // <task>/train.h5
//   ds::NearestSolutions nn(bank.data);
//   ds::Mat guesses = nn.draw(y, 10, 0, seed);  // 10 x n, the nearest condition's first
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "diffusolve/dataset.hpp"
#include "diffusolve/task.hpp"

namespace ds {

/// A bank as read from its file.
struct SolutionBank {
  std::string path;  ///< the file read
  Dataset data;      ///< its contents
};

/// Opens `path`, or with `path` empty the task's shipped <task>/train.h5 on the data search path
/// (data/README.md). Throws InvalidInput naming `generator`, `source` (how the user named the
/// file: the flag --data, or an option such as dm's start_data) and the file when there is none,
/// when it cannot be read, when it belongs to another task or has other dimensions, or when it
/// holds no verified solution.
SolutionBank open_solution_bank(const Task& task, std::string path, const std::string& generator,
                                const std::string& source = "--data");

/// The verified solutions (finite x) of a dataset, grouped by condition, for nearest-condition
/// lookups. Copies what it needs: the dataset may go away afterwards.
class NearestSolutions {
 public:
  NearestSolutions() = default;
  explicit NearestSolutions(const Dataset& d);

  /// Conditions with at least one verified solution, and those solutions in all.
  std::size_t conditions() const { return scaled_.size(); }
  std::size_t solutions() const { return total_; }

  /// `count` x n rows (see the file comment). Throws InvalidInput when the bank is empty or y
  /// has another size than the bank's conditions; `who` names the caller in the message.
  Mat draw(const Vec& y, int count, std::size_t pool, std::uint64_t seed,
           const std::string& who) const;
  /// The same rows as draw(), and in `conditions` (count x k) the bank condition each row is a
  /// solution of (retrieval-conditioned models use both).
  Mat draw(const Vec& y, int count, std::size_t pool, std::uint64_t seed, const std::string& who,
           Mat& conditions) const;

 private:
  Vec lower_, scale_;
  std::vector<Vec> scaled_;                  // y on [0, 1] of each condition kept
  std::vector<Vec> raw_;                     // ... and as the bank holds it
  std::vector<std::vector<Vec>> solutions_;  // its verified x
  std::size_t total_ = 0;
  Eigen::Index n_ = 0;
};

}  // namespace ds
