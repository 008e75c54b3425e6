// diffusolve/generator.hpp — proposes initial guesses x0 ~ p(x | y).
//
// Example:
//   generator.prepare(task);                        // load a model, check dimensions
//   ds::Mat guesses = generator.generate(task, y, 10, seed);   // 10 rows, n columns
#pragma once

#include <cstdint>
#include <string>

#include "diffusolve/options.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/types.hpp"

namespace ds {

class Generator : public Configurable {
 public:
  ~Generator() override = default;
  virtual std::string name() const = 0;
  /// Called once before generate() for a task (load models, check dimensions); throws
  /// InvalidInput when the generator cannot serve this task.
  virtual void prepare(const Task& task) { (void)task; }
  /// `count` guesses for condition y, one per row (count x n). Deterministic for a given seed.
  virtual Mat generate(const Task& task, const Vec& y, int count, std::uint64_t seed) = 0;
  /// What the guesses are expected to be (lets the solver choose a warm-start profile).
  virtual StartHint hint() const { return StartHint::kUnknown; }
  /// Provenance: e.g. the model file hash; empty when not applicable.
  virtual std::string provenance() const { return {}; }
};

}  // namespace ds
