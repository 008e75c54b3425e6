// diffusolve/learn/cvae_lstm_generator.hpp — the CVAE-LSTM baseline (Li et al. 2023) as a
// ds::Generator ("cvae-lstm").
//
// For tasks whose x is "non-control variables, then a control sequence" (TaskSpec::sequence_*:
// two_car and quadrotor t_f, cr3bp the three times and m_f): a conditional VAE with a Gaussian-
// mixture prior samples the non-control variables given y; an LSTM then outputs the control
// sequence step by step (autoregressive, teacher forcing in training) given y and those
// variables. Everything is on the task's box normalised to [-1, 1].
//
// Example:
//   dsrun train --task two_car --generator cvae-lstm --data data/two_car/train.h5 --out c.h5
//   dsrun --task two_car --generator cvae-lstm --model c.h5
#pragma once

#include <memory>
#include <string>

#include "diffusolve/generator.hpp"

namespace ds::learn {

class CvaeLstmGenerator : public Generator {
 public:
  CvaeLstmGenerator();
  ~CvaeLstmGenerator() override;
  std::string name() const override { return "cvae-lstm"; }
  void prepare(const Task& task) override;
  Mat generate(const Task& task, const Vec& y, int count, std::uint64_t seed) override;
  std::string provenance() const override;
  StartHint hint() const override;
  bool trainable() const override { return true; }
  void train(const Task& task, const TrainRequest& req, const TrainProgressFn& progress) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ds::learn
