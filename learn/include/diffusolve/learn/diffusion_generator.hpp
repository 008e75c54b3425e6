// diffusolve/learn/diffusion_generator.hpp — the conditional diffusion generators dm (DiffuSolve)
// and cdm (DiffuSolve+, with the constraint-violation loss), as ds::Generator.
//
// No LibTorch in this header (the implementation hides it), so plugins that instantiate these
// classes compile fast. The model: a residual MLP denoiser eps_theta(x_k, k, y) on x normalised
// to [-1, 1] by the task's box, conditioned on the diffusion step (sinusoidal embedding + MLP)
// and on y (an MLP embedding, replaced by a learned null embedding with probability p_uncond:
// classifier-free guidance). Cosine noise schedule over K steps, noise prediction, EMA weights.
// cdm adds lambda * E[(1/k) V(clip(x0_hat), y)] with V from the task's own constraint templates
// on tensors (its LibTorch companion), the condition never dropped in that term.
//
// Sampling: `sampler=ddpm` (all K steps) or `ddim` (`steps` strided steps, deterministic given
// the seed), guided noise c * eps(x, k, y) + (1 - c) * eps(x, k, null) with c = `guidance`;
// from pure noise (`start=noise`) or from the bank's nearest-condition optima noised to
// `start_level` (`start=nearest`, SDEdit); `candidates` > 1 keeps, per guess, the least violating
// (raw V at y) of that many samples.
//
// Example:
//   dsrun train --task two_car --generator cdm --data data/two_car/train.h5 --out cdm.h5
//   dsrun --task two_car --generator cdm --model cdm.h5 --generator-opt sampler=ddim
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "diffusolve/generator.hpp"

namespace ds::learn {

class DiffusionGenerator : public Generator {
 public:
  explicit DiffusionGenerator(bool constrained);
  ~DiffusionGenerator() override;
  std::string name() const override { return constrained_ ? "cdm" : "dm"; }
  void prepare(const Task& task) override;
  Mat generate(const Task& task, const Vec& y, int count, std::uint64_t seed) override;
  std::string provenance() const override;
  StartHint hint() const override;
  bool trainable() const override { return true; }
  void train(const Task& task, const TrainRequest& req, const TrainProgressFn& progress) override;

 protected:
  /// Draws each request's noise for all its `count` rows, then denoises only the asked rows, of
  /// every request in one batch.
  std::vector<Mat> compute_rows(const Task& task,
                                const std::vector<GuessRequest>& requests) override;

 private:
  /// One sample per asked row (compute_rows draws `candidates` of them per row through this).
  std::vector<Mat> sample_rows(const Task& task, const std::vector<GuessRequest>& requests);
  struct Impl;
  bool constrained_;
  std::unique_ptr<Impl> impl_;
};

/// The precision of a dm / cdm model on the held-out rows of its training data (the same
/// validation split: the model's seed and fraction): the x0-reconstruction error at noise levels
/// (fractions of its K steps; RMS over rows and variables on the unit box [-1, 1] of the model's
/// normalisation, x0 clipped to it), next to the lookup's error: each held-out optimum against
/// the nearest-in-x optimum of one of its condition's nearest other training conditions, as the
/// retrieval models are paired (the bound a lookup that picked the right neighbour would reach).
struct DenoiserPrecision {
  std::string model, prediction;  ///< the file; eps, x0 or v
  bool retrieval = false;
  long long rows = 0;          ///< held-out rows evaluated
  bool same_dataset = false;   ///< the data file is the one the model was trained on (SHA-256)
  std::vector<double> levels;  ///< fractions of K
  std::vector<double> x0_rmse;
  double lookup_rmse = std::numeric_limits<double>::quiet_NaN();
};

/// Evaluates `model_path` on `data_path` (its training set; at most `max_rows` held-out rows,
/// 0: all). Throws InvalidInput naming the file for another task's model or data.
/// Example: DenoiserPrecision p = denoiser_precision(task, "data/two_car/cdm.h5",
///                                                   "data/two_car/train.h5", 4000);
DenoiserPrecision denoiser_precision(const Task& task, const std::string& model_path,
                                     const std::string& data_path, long long max_rows);

}  // namespace ds::learn
