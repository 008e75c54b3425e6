// diffusolve/learn/torch_util.hpp — shared LibTorch helpers of the learned generators: threads and
// devices, seeded generators, normalisation to the unit box, training data from a dataset,
// modules and Adam state to and from model files, EMA.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "diffusolve/dataset.hpp"
#include "diffusolve/generator.hpp"
#include "diffusolve/model_file.hpp"
#include "diffusolve/task.hpp"

namespace ds::learn {

/// LibTorch intra-op threads: n > 0 as given, 0 = every core of this process.
void set_threads(int n);
/// "cpu", or "cuda" when LibTorch was built with it (else InvalidInput naming the device).
torch::Device pick_device(const std::string& name);
/// A CPU generator seeded with `seed` (sampling and training are reproducible per seed).
at::Generator make_generator(std::uint64_t seed);

/// Maps x and y between boxes and [-1, 1] (per column; a degenerate range maps to 0). y's box is
/// the task's condition box; x's is the task's variable box (from_task) or the box the training
/// optima occupy (from_data), which a model stores (store / from_model).
struct Normaliser {
  torch::Tensor x_lo, x_hi, y_lo, y_hi;  // float32 (n), (max(k, 1))
  static Normaliser from_task(const Task& task);
  /// The task's boxes, with x's replaced column by column by the range of `x` (rows, n), widened
  /// by `pad` of that range on each side and by at least 1e-3 of the task's range in all, and
  /// kept inside the task's bounds. Optima fill a small part of the bounds on some variables
  /// (quadrotor's t_f: [4.3, 4.7] s of [1, 10]): over the task's box, the model's unit-scale
  /// errors on them are large in physical units.
  static Normaliser from_data(const Task& task, const torch::Tensor& x, double pad = 0.05);
  static Normaliser from_model(const ModelFile& m, const std::string& path);
  void store(ModelFile& m) const;
  torch::Tensor x_to_unit(const torch::Tensor& x) const;
  torch::Tensor x_from_unit(const torch::Tensor& u) const;
  torch::Tensor y_to_unit(const torch::Tensor& y) const;
  torch::Tensor y_from_unit(const torch::Tensor& u) const;
  /// One condition (k) -> unit tensor (max(k, 1)).
  torch::Tensor condition(const Vec& y) const;
  /// Unit rows (B, n) -> rows in the box, as doubles clipped into [lower, upper].
  Mat to_box(const torch::Tensor& u, const Task& task) const;
};

/// The verified solutions of a dataset, normalised, split into training and validation rows.
struct TrainingData {
  DatasetInfo info;
  std::string sha256;
  Normaliser norm;
  torch::Tensor train_x, train_y, val_x, val_y;  // float32, unit box
  std::int64_t rows() const { return train_x.size(0) + val_x.size(0); }
  /// Re-expresses the rows over another normaliser's x box (a model trained further from another
  /// model's weights keeps that model's box).
  void renormalise(const Normaliser& to);
};
/// Reads `path` (must belong to `task`: name and dimensions), keeps verified attempts with finite
/// x, splits off `validation` of the rows (seeded). `x_range` is "data" (Normaliser::from_data:
/// the box of these optima, the default) or "bounds" (the task's box). Throws InvalidInput naming
/// the file or the value.
TrainingData load_training_data(const std::string& path, const Task& task, double validation = 0.1,
                                std::uint64_t seed = 1, const std::string& x_range = "data");
/// The training option x_range of the learned generators (values data, bounds).
OptionSpec x_range_option();

/// Sets every option in a JSON object text {"name": "value", ...} (a dataset's task_options).
void apply_json_options(Configurable& c, const std::string& json_text, const std::string& what);

/// Parameters and buffers <-> model-file arrays named prefix + module path.
void save_module(torch::nn::Module& m, ModelFile& f, const std::string& prefix);
void load_module(torch::nn::Module& m, const ModelFile& f, const std::string& prefix,
                 const std::string& path);
/// Adam moments and step counts (checkpoints).
void save_adam(torch::optim::Adam& opt, torch::nn::Module& m, ModelFile& f,
               const std::string& prefix);
void load_adam(torch::optim::Adam& opt, torch::nn::Module& m, const ModelFile& f,
               const std::string& prefix, const std::string& path);
/// dst's parameters = src's.
void copy_parameters(torch::nn::Module& src, torch::nn::Module& dst);
/// ema = decay * ema + (1 - decay) * net.
void ema_update(torch::nn::Module& net, torch::nn::Module& ema, double decay);

}  // namespace ds::learn

namespace ds::learn {

/// One model's side of the shared training loop (run_training).
struct TrainHooks {
  /// Names of the per-epoch figures step() returns after the total, as columns of the loss CSV:
  /// loss terms end in "_loss" (e.g. {"diffusion_loss", "violation_loss", "weight"}).
  std::vector<std::string> parts;
  /// One minibatch (unit-box x and y): forward, backward, optimiser step. Returns
  /// {total, part_1, ..., part_m}.
  std::function<std::vector<double>(const torch::Tensor& x, const torch::Tensor& y,
                                    at::Generator& g)>
      step;
  /// Loss on the held-out rows (fixed noise), or 0 when there are none.
  std::function<double()> validate;
  /// Optional further held-out figures, one CSV column each after validation_loss (e.g. the
  /// x0-reconstruction error at several noise levels): their names and, per epoch, values.
  std::vector<std::string> validation_parts;
  std::function<std::vector<double>()> validate_parts;
  /// The model file: checkpoint = also the training state (optimiser, raw weights).
  std::function<ModelFile(bool checkpoint, int epochs_done)> make_file;
  /// Restores the training state from a checkpoint written by make_file(true, ...).
  std::function<void(const ModelFile& checkpoint, const std::string& path)> restore;
};

/// Epochs over shuffled minibatches (seeded per epoch, so a resumed run continues exactly),
/// MODEL.loss.csv, a checkpoint MODEL.ckpt after every epoch (resumed when its
/// "hyperparameters" attribute equals `hyper`), progress, then MODEL. Interrupt-safe: every file
/// is written atomically.
void run_training(const TrainRequest& req, const TrainingData& data, const std::string& generator,
                  const std::string& task, const std::string& hyper, int epochs, int batch,
                  TrainHooks& hooks, const TrainProgressFn& progress);

}  // namespace ds::learn

namespace ds::learn {

/// The model file of a learned generator: the "model" option, or the shipped default
/// <task>/<generator>.h5 on the data search path (a missing default names the command that
/// trains it). Checks generator, task and dimensions; *path receives the file used.
ModelFile load_model_for(const OptionSet& options, const std::string& generator, const Task& task,
                         std::string* path);

/// The learned generators' "hint" option (unknown | near_optimal, default `def`) and its value:
/// what the solver is told about the guesses (near_optimal selects its warm profile under
/// profile=auto).
OptionSpec hint_option(const std::string& def);
StartHint hint_from(const OptionSet& options);

/// Attributes every model file carries: generator, task, n, k, hyper-parameters, dataset and its
/// hash, task options, git revision, time, command, epochs done.
std::map<std::string, std::string> model_attrs(const std::string& generator, const Task& task,
                                               const TrainRequest& req, const TrainingData& data,
                                               const std::string& hyper, int epochs_done);

}  // namespace ds::learn
