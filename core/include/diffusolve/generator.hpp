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
  double elapsed_s = 0.0;      ///< training time so far, s, over every run (resumes included)
  int first_epoch = 0;         ///< epochs already done when this run started (a resume's start)
  double run_elapsed_s = 0.0;  ///< this run's time, s: ETA = run_elapsed_s / (epoch -
                               ///< first_epoch) x (epochs - epoch)
};
using TrainProgressFn = std::function<void(const TrainProgress&)>;

/// One condition's share of Generator::generate_many: rows `rows` of generate(task, y, count,
/// seed).
struct GuessRequest {
  Vec y;
  int count = 0;
  std::uint64_t seed = 0;
  std::vector<int> rows;
};

class Generator : public Configurable {
 public:
  ~Generator() override = default;
  virtual std::string name() const = 0;
  /// Called once before generate() for a task (load models, check dimensions); throws
  /// InvalidInput when the generator cannot serve this task.
  virtual void prepare(const Task& task) { (void)task; }
  /// `count` guesses for condition y, one per row (count x n). Deterministic for a given seed.
  virtual Mat generate(const Task& task, const Vec& y, int count, std::uint64_t seed) = 0;
  /// For each request r, rows r.rows of generate(task, r.y, r.count, r.seed), in the order
  /// given, computing only those where the generator can: a `dsrun collect --shard i/N` process
  /// needs 2 of a condition's 64 guesses, for hundreds of conditions at a time. Throws
  /// InvalidInput for a row outside [0, r.count); then calls compute_rows().
  std::vector<Mat> generate_many(const Task& task, const std::vector<GuessRequest>& requests) {
    for (const GuessRequest& r : requests)
      for (int row : r.rows)
        if (row < 0 || row >= r.count)
          throw InvalidInput("generator '" + name() + "': row " + std::to_string(row) +
                             " asked of " + std::to_string(r.count) + " guesses");
    return compute_rows(task, requests);
  }
  /// Rows `rows` of generate(task, y, count, seed): generate_many for one condition.
  ///
  /// Example: `generator.generate_rows(task, y, 64, seed, {3, 35})` is a 2 x n matrix.
  Mat generate_rows(const Task& task, const Vec& y, int count, std::uint64_t seed,
                    const std::vector<int>& rows) {
    return generate_many(task, {GuessRequest{y, count, seed, rows}}).front();
  }
  /// What the guesses are expected to be (lets the solver choose a warm-start profile).
  virtual StartHint hint() const { return StartHint::kUnknown; }
  /// The start hint of row `row` of a condition's `count` guesses: hint(), unless rows come
  /// from different generators (a mixture: its component's hint).
  virtual StartHint hint_of_row(int count, int row) const {
    (void)count, (void)row;
    return hint();
  }
  /// Provenance: e.g. the model file hash; empty when not applicable.
  virtual std::string provenance() const { return {}; }
  /// True for generators that `dsrun train` can fit.
  virtual bool trainable() const { return false; }
  /// Fits the generator to req.data and writes req.out; throws InvalidInput on bad input.
  virtual void train(const Task& task, const TrainRequest& req, const TrainProgressFn& progress) {
    (void)task, (void)req, (void)progress;
    throw InvalidInput("generator '" + name() + "' is not trainable");
  }

 protected:
  /// generate_many's work, its rows already checked. The default calls generate() for each
  /// request and keeps the asked rows. Generators whose rows are separate draws (dm, cdm)
  /// override it and compute the asked rows of all requests as one batch; their rows then equal
  /// generate()'s up to the float rounding of another batch.
  virtual std::vector<Mat> compute_rows(const Task& task,
                                        const std::vector<GuessRequest>& requests) {
    std::vector<Mat> out;
    for (const GuessRequest& r : requests) {
      const Mat all = generate(task, r.y, r.count, r.seed);
      if (all.rows() != r.count)
        throw InvalidInput("generator '" + name() + "' returned " + std::to_string(all.rows()) +
                           " guesses, asked for " + std::to_string(r.count));
      Mat part(static_cast<Eigen::Index>(r.rows.size()), all.cols());
      for (std::size_t i = 0; i < r.rows.size(); ++i)
        part.row(static_cast<Eigen::Index>(i)) = all.row(r.rows[i]);
      out.push_back(std::move(part));
    }
    return out;
  }
};

}  // namespace ds
