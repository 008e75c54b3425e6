// diffusolve/generator.hpp — proposes initial guesses x0 ~ p(x | y).
//
// Example:
//   generator.prepare(task);                        // load a model, check dimensions
//   ds::Mat guesses = generator.generate(task, y, 10, seed);   // 10 rows, n columns
//
// Learned generators are also trainable (`dsrun train`): trainable() is true and train() fits a
// model to a dataset and writes the model file.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/options.hpp"
#include "diffusolve/task.hpp"
#include "diffusolve/types.hpp"

namespace ds {

/// What `dsrun train` asks of a trainable generator. Zero / negative numbers mean "the
/// generator's default".
struct TrainRequest {
  std::string data;         ///< dataset (HDF5); its verified attempts are the training set
  std::string out;          ///< model file to write (checkpoints: out + ".ckpt")
  std::string task_plugin;  ///< path of the task plugin (its LibTorch companion gives V for cdm)
  int epochs = 0;
  int batch = 0;
  double lr = 0.0;
  double lambda = -1.0;     ///< cdm: weight of the violation loss
  double validation = 0.1;  ///< fraction of the data held out
  std::uint64_t seed = 1;
  int threads = 0;             ///< 0: every core
  std::string device = "cpu";  ///< "cpu" or "cuda" (where LibTorch has it)
  bool resume = true;          ///< continue from the checkpoint when it matches
  std::string command;         ///< the command line (provenance)
};

/// Reported after every epoch.
struct TrainProgress {
  int epoch = 0, epochs = 0;
  double train_loss = 0.0;  ///< the total minimised (e.g. diffusion + lambda * violation)
  std::vector<std::pair<std::string, double>> parts;  ///< its named terms, epoch means
  double validation_loss = 0.0;                       ///< held-out rows
  double elapsed_s = 0.0;
};
using TrainProgressFn = std::function<void(const TrainProgress&)>;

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
  /// True for generators that `dsrun train` can fit.
  virtual bool trainable() const { return false; }
  /// Fits the generator to req.data and writes req.out; throws InvalidInput on bad input.
  virtual void train(const Task& task, const TrainRequest& req, const TrainProgressFn& progress) {
    (void)task, (void)req, (void)progress;
    throw InvalidInput("generator '" + name() + "' is not trainable");
  }
};

}  // namespace ds
