// dsrun train — fits a trainable generator (dm, cdm, cvae-lstm) to a dataset and writes its model
// file, with a progress bar of the losses, a loss-curve CSV (MODEL.loss.csv) and its plot
// (MODEL.loss.svg), and per-epoch checkpoints (MODEL.ckpt) that a rerun resumes from.
#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "commands.hpp"
#include "diffusolve/experiment/svg_chart.hpp"
#include "diffusolve/files.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/provenance.hpp"

namespace dsrun {
int cmd_train(const TrainArgs& a, const std::string& command_line) {
  if (a.task.empty()) throw ds::InvalidInput("dsrun train needs --task (a path or a name)");
  if (a.data.empty()) throw ds::InvalidInput("dsrun train needs --data FILE (a dataset)");
  if (a.out.empty()) throw ds::InvalidInput("dsrun train needs --out MODEL (the model file)");
  if (a.epochs < 0) throw ds::InvalidInput("--epochs: expected a positive number");
  if (a.batch < 0) throw ds::InvalidInput("--batch: expected a positive number");
  if (a.lr < 0 || !std::isfinite(a.lr)) throw ds::InvalidInput("--lr: expected a positive number");
  if (a.threads < 0) throw ds::InvalidInput("--threads: expected >= 0 (0: every core)");
  if (!(a.validation >= 0 && a.validation < 1))
    throw ds::InvalidInput("--validation: expected a fraction in [0, 1)");
  ds::PluginDescription td, gd;
  auto task = ds::load_task(a.task, &td);
  auto gen = ds::load_generator(a.generator, &gd);
  apply_options(*task, a.task_opts, "--task-opt");
  apply_options(*gen, a.generator_opts, "--generator-opt");
  if (!gen->trainable())
    throw ds::InvalidInput("--generator " + a.generator + ": generator '" + gd.name +
                           "' is not trainable (dm, cdm and cvae-lstm are)");
  ds::TrainRequest req;
  req.data = a.data;
  req.out = a.out;
  req.task_plugin = td.path;
  req.epochs = a.epochs;
  req.batch = a.batch;
  req.lr = a.lr;
  req.lambda = a.has_lambda ? a.lambda : -1.0;
  req.validation = a.validation;
  req.seed = a.seed;
  req.threads = a.threads;
  req.device = a.device;
  req.resume = !a.no_resume;
  req.command = command_line;
  if (!a.quiet)
    std::fprintf(stderr, "diffusolve train: task %s, generator %s, data %s -> %s\n",
                 task->name().c_str(), gd.name.c_str(), a.data.c_str(), a.out.c_str());
  const bool tty = ::isatty(2) != 0;
  gen->train(*task, req, [&](const ds::TrainProgress& p) {
    if (a.quiet || a.no_progress) return;
    // This run's pace: a resumed run's earlier epochs ran at another time, perhaps another load.
    const int done_here = p.epoch - p.first_epoch;
    const double eta = done_here > 0 ? p.run_elapsed_s / done_here * (p.epochs - p.epoch) : 0.0;
    std::string parts;
    for (auto [name, v] : p.parts) {
      if (name.ends_with("_loss")) name.resize(name.size() - 5);  // "diffusion 0.25"
      char buf[64];
      std::snprintf(buf, sizeof buf, "%s%s %.4g", parts.empty() ? "" : ", ", name.c_str(), v);
      parts += buf;
    }
    std::fprintf(stderr, "%sepoch %d/%d  loss %.4g (%s)  validation %.4g  %.0f s, ETA %.0f s%s",
                 tty ? "\r" : "", p.epoch, p.epochs, p.train_loss, parts.c_str(), p.validation_loss,
                 p.elapsed_s, eta, tty ? "\033[K" : "\n");
    if (tty && p.epoch == p.epochs) std::fputc('\n', stderr);
  });
  ds::write_text_atomic(a.out + ".loss.svg",
                        ds::loss_chart(a.out + ".loss.csv", gd.name + " on " + task->name() +
                                                                ": losses per epoch (log scale)"));
  if (!a.quiet)
    std::fprintf(stderr, "wrote %s, %s.loss.csv, %s.loss.svg\n", a.out.c_str(), a.out.c_str(),
                 a.out.c_str());
  return 0;
}

}  // namespace dsrun
