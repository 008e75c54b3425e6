// dm / cdm: conditional diffusion over normalised x, LibTorch (see diffusion_generator.hpp).
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>

#include "diffusolve/dataset.hpp"
#include "diffusolve/learn/diffusion_generator.hpp"
#include "diffusolve/learn/task_violation.hpp"
#include "diffusolve/learn/torch_loader.hpp"
#include "diffusolve/learn/torch_util.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/model_file.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/projection.hpp"
#include "diffusolve/provenance.hpp"
#include "diffusolve/solution_bank.hpp"
#include "diffusolve/verify.hpp"
#include "unet1d.hpp"

namespace ds::learn {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Arch {
  int n = 0, k = 0;
  int hidden = 256, blocks = 3, embed = 128;
  int diffusion_steps = 500;
  std::string prediction = "eps";  // what the network outputs: eps, x0 or v
  // Retrieval conditioning: the network also sees a bank optimum x_nn of a nearby condition
  // y_nn (inputs [x_t, x_nn] and [y, y - y_nn]) and denoises the residual (x - x_nn) / scale.
  bool retrieval = false;
  // The denoiser's body: mlp (residual MLP blocks over x) or unet (a 1-D temporal U-Net over
  // the task's sequence layout, unet1d.hpp), with the U-Net's width, level multipliers and
  // residual blocks per level.
  std::string denoiser = "mlp";
  int unet_width = 64, unet_blocks = 1;
  std::string unet_mults = "1,2,4";
  SequenceIndex seq;   // the task's sequence layout (unet)
  std::string layout;  // the same as text, recorded in the model file ("" without a layout)
  int kc() const { return std::max(k, 1); }
  /// The U-Net's shape, "WIDTH x MULTS x BLOCKS" ("-" for an MLP), as the init check names it.
  std::string unet_text() const {
    return denoiser == "unet" ? std::to_string(unet_width) + " x " + unet_mults + " x " +
                                    std::to_string(unet_blocks)
                              : "-";
  }
  /// n, k and the sequence layout of `task`.
  void set_task(const Task& task) {
    const TaskSpec& sp = task.spec();
    n = task.num_variables();
    k = task.num_conditions();
    seq = SequenceIndex();
    layout.clear();
    if (sp.sequence_steps <= 0) return;
    seq.steps = sp.sequence_steps;
    seq.channels = sp.sequence_width;
    for (int st = 0; st < sp.sequence_steps; ++st)
      for (int j = 0; j < sp.sequence_width; ++j) seq.seq.push_back(sequence_index(sp, st, j));
    for (int i = 0; i < sp.sequence_offset; ++i) seq.scalars.push_back(i);
    layout = "offset " + std::to_string(sp.sequence_offset) + ", steps " +
             std::to_string(sp.sequence_steps) + ", width " + std::to_string(sp.sequence_width) +
             ", x index of step 1 control 0 " + std::to_string(sequence_index(sp, 1, 0)) +
             ", of step 0 control 1 " +
             std::to_string(sp.sequence_width > 1 ? sequence_index(sp, 0, 1) : -1);
  }
};

/// The clean sample and the noise that a denoiser output `out` at x_t stands for, at
/// alpha_bar `abt` (a tensor broadcasting over the rows: (B, 1) or a scalar).
struct Prediction {
  torch::Tensor x0, eps;
};
Prediction interpret(const std::string& prediction, const torch::Tensor& out,
                     const torch::Tensor& xt, const torch::Tensor& abt) {
  const torch::Tensor sa = abt.sqrt(), sb = (1 - abt).sqrt();
  if (prediction == "x0") return {out, (xt - sa * out) / sb};
  if (prediction == "v") return {sa * xt - sb * out, sb * xt + sa * out};
  return {(xt - sb * out) / sa, out};
}

/// The same at a scalar alpha_bar, its square roots taken in double (as the samplers always
/// have: models trained before the option sample exactly as they did).
Prediction interpret(const std::string& prediction, const torch::Tensor& out,
                     const torch::Tensor& xt, double abt) {
  const double sa = std::sqrt(abt), sb = std::sqrt(1 - abt);
  if (prediction == "x0") return {out, (xt - sa * out) / sb};
  if (prediction == "v") return {sa * xt - sb * out, sb * xt + sa * out};
  return {(xt - sb * out) / sa, out};
}

/// The regression target of each prediction for clean x0, noise eps at alpha_bar abt.
torch::Tensor target_of(const std::string& prediction, const torch::Tensor& x0,
                        const torch::Tensor& eps, const torch::Tensor& abt) {
  if (prediction == "x0") return x0;
  if (prediction == "v") return abt.sqrt() * eps - (1 - abt).sqrt() * x0;
  return eps;
}

/// Min-SNR-gamma loss weights (Hang et al., "Efficient Diffusion Training via Min-SNR Weighting
/// Strategy", 2023) for each prediction: the x0 error weighted by min(SNR, gamma).
torch::Tensor min_snr_weight(const std::string& prediction, const torch::Tensor& abt,
                             double gamma) {
  const torch::Tensor snr = abt / (1 - abt);
  const torch::Tensor clipped = torch::clamp_max(snr, gamma);
  if (prediction == "x0") return clipped;
  if (prediction == "v") return clipped / (snr + 1);
  return clipped / snr;
}

constexpr const char* kPredictions[] = {"eps", "x0", "v"};

// Sinusoidal embedding of the step index (dim even).
torch::Tensor step_embedding(const torch::Tensor& t, int dim) {
  const int half = dim / 2;
  auto freqs =
      torch::exp(-std::log(10000.0) *
                 torch::arange(half, torch::TensorOptions().dtype(torch::kFloat32)) / half);
  auto args = t.to(torch::kFloat32).unsqueeze(1) * freqs.unsqueeze(0);
  return torch::cat({torch::sin(args), torch::cos(args)}, 1);
}

struct BlockImpl : torch::nn::Module {
  explicit BlockImpl(int h)
      : norm(register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({h})))),
        film(register_module("film", torch::nn::Linear(h, 2 * h))),
        fc1(register_module("fc1", torch::nn::Linear(h, h))),
        fc2(register_module("fc2", torch::nn::Linear(h, h))) {}
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& cond) {
    auto ss = film(torch::silu(cond)).chunk(2, 1);
    auto z = norm(x) * (1 + ss[0]) + ss[1];
    z = fc2(torch::silu(fc1(torch::silu(z))));
    return x + z;
  }
  torch::nn::LayerNorm norm;
  torch::nn::Linear film, fc1, fc2;
};
TORCH_MODULE(Block);

struct DenoiserImpl : torch::nn::Module {
  explicit DenoiserImpl(const Arch& a) : arch(a) {
    const int r = a.retrieval ? 2 : 1;  // retrieval: [x_t, x_nn] and [y, y - y_nn]
    if (a.denoiser == "unet")
      unet = register_module("unet",
                             UNet1d(a.seq, r, a.unet_width, parse_mults(a.unet_mults, "unet_mults"),
                                    a.unet_blocks, a.hidden));
    else
      in = register_module("in", torch::nn::Linear(r * a.n, a.hidden));
    t1 = register_module("t1", torch::nn::Linear(a.embed, a.hidden));
    t2 = register_module("t2", torch::nn::Linear(a.hidden, a.hidden));
    y1 = register_module("y1", torch::nn::Linear(r * a.kc(), a.hidden));
    if (a.retrieval) res_scale = register_buffer("res_scale", torch::ones({a.n}));
    y2 = register_module("y2", torch::nn::Linear(a.hidden, a.hidden));
    null_y = register_parameter("null_y", torch::zeros({a.hidden}));
    if (unet) return;
    for (int b = 0; b < a.blocks; ++b)
      blocks.push_back(register_module("block" + std::to_string(b), Block(a.hidden)));
    out_norm =
        register_module("out_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({a.hidden})));
    out = register_module("out", torch::nn::Linear(a.hidden, a.n));
  }
  /// x (B, n) normalised, t (B) long, y (B, k) normalised, drop (B) bool: use the null condition.
  /// Retrieval: x is [x_t, x_nn] (B, 2n) and y is [y, y - y_nn] (B, 2k).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& y,
                        const torch::Tensor& drop) {
    auto te = t2(torch::silu(t1(step_embedding(t, arch.embed))));
    auto ye = y2(torch::silu(y1(y)));
    ye = torch::where(drop.unsqueeze(1), null_y.unsqueeze(0).expand_as(ye), ye);
    auto cond = te + ye;
    if (unet) return unet->forward(x, cond);
    auto h = in(x);
    for (auto& b : blocks) h = b->forward(h, cond);
    return out(torch::silu(out_norm(h)));
  }
  Arch arch;
  torch::nn::Linear in{nullptr}, t1{nullptr}, t2{nullptr}, y1{nullptr}, y2{nullptr};
  torch::Tensor null_y;
  torch::Tensor res_scale;  // retrieval: the residual's scale per variable (unit box)
  std::vector<Block> blocks;
  torch::nn::LayerNorm out_norm{nullptr};
  torch::nn::Linear out{nullptr};
  UNet1d unet{nullptr};
};
TORCH_MODULE(Denoiser);

// Cosine schedule (Nichol & Dhariwal 2021): alpha_bar(t) for t = 1..K, betas clipped at 0.999.
struct Schedule {
  torch::Tensor beta, alpha, alpha_bar;  // (K), index t-1 for step t
  explicit Schedule(int K) {
    constexpr double s = 0.008;
    std::vector<double> ab(static_cast<std::size_t>(K) + 1);
    for (int t = 0; t <= K; ++t) {
      const double f = std::cos((static_cast<double>(t) / K + s) / (1 + s) * kPi / 2);
      ab[static_cast<std::size_t>(t)] = f * f;
    }
    std::vector<float> b(static_cast<std::size_t>(K)), a(b.size()), abar(b.size());
    double prod = 1.0;
    for (int t = 1; t <= K; ++t) {
      const double bt = std::min(1.0 - ab[t] / ab[t - 1], 0.999);
      prod *= 1.0 - bt;
      b[static_cast<std::size_t>(t - 1)] = static_cast<float>(bt);
      a[static_cast<std::size_t>(t - 1)] = static_cast<float>(1.0 - bt);
      abar[static_cast<std::size_t>(t - 1)] = static_cast<float>(prod);
    }
    beta = torch::tensor(b);
    alpha = torch::tensor(a);
    alpha_bar = torch::tensor(abar);
  }
};

// The samplers of compute_rows, from x at step T (T = K: pure noise; T < K: a start noised to
// step T, start=nearest). pred_at(x, t): the guided estimate at step t, its x0 clipped to the
// box and its eps the noise consistent with that x0; draw(): fresh noise of x's shape. DDPM:
// ancestral sampling through every step, as the paper samples.
template <class Pred, class Draw>
torch::Tensor sample_ddpm(torch::Tensor x, const Schedule& sched, int T, const Pred& pred_at,
                          const Draw& draw) {
  const auto ab = sched.alpha_bar, al = sched.alpha, be = sched.beta;
  for (int t = T; t >= 1; --t) {
    const double abt = ab[t - 1].item<double>(), at = al[t - 1].item<double>();
    const double abp = t > 1 ? ab[t - 2].item<double>() : 1.0, bt = be[t - 1].item<double>();
    const torch::Tensor x0 = pred_at(x, t).x0;
    // Posterior q(x_{t-1} | x_t, x0): mean and variance beta_tilde.
    torch::Tensor mean =
        (std::sqrt(abp) * bt / (1 - abt)) * x0 + (std::sqrt(at) * (1 - abp) / (1 - abt)) * x;
    if (t > 1) {
      const double var = bt * (1 - abp) / (1 - abt);
      x = mean + std::sqrt(var) * draw();
    } else {
      x = mean;
    }
  }
  return x;
}

// DDIM on S of the steps T..1, evenly spaced (Song et al., "Denoising Diffusion Implicit Models",
// eq. 12). eta = 0: deterministic; eta = 1: each step adds the noise of the DDPM posterior
// between its two steps, so that with S = T it is the DDPM sampler above (the same draws, in the
// same order: none at the last step). No draw at eta = 0, as before the option.
template <class Pred, class Draw>
torch::Tensor sample_ddim(torch::Tensor x, const Schedule& sched, int T, int S, const Pred& pred_at,
                          double eta, const Draw& draw) {
  const auto ab = sched.alpha_bar;
  std::vector<int> ts;
  for (int i = 0; i < S; ++i)
    ts.push_back(T - static_cast<int>(std::llround(static_cast<double>(i) * T / S)));
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const int t = ts[i];
    const int tp = i + 1 < ts.size() ? ts[i + 1] : 0;
    const double abt = ab[t - 1].item<double>(), abp = tp > 0 ? ab[tp - 1].item<double>() : 1.0;
    const Prediction p = pred_at(x, t);
    const torch::Tensor &x0 = p.x0, &e = p.eps;
    if (eta == 0.0 || tp == 0) {
      x = std::sqrt(abp) * x0 + std::sqrt(1 - abp) * e;
      continue;
    }
    const double sigma = eta * std::sqrt((1 - abp) / (1 - abt) * (1 - abt / abp));
    x = std::sqrt(abp) * x0 + std::sqrt(std::max(0.0, 1 - abp - sigma * sigma)) * e +
        sigma * draw();
  }
  return x;
}

std::string json_text(const nlohmann::json& j) {
  return j.dump();
}

}  // namespace

struct DiffusionGenerator::Impl {
  Arch arch;
  Denoiser net{nullptr};
  std::unique_ptr<Schedule> sched;
  Normaliser norm;
  std::string model_path, model_sha;
  std::string loaded_for;  // task the model is loaded for
  // start=nearest: the bank's verified solutions, and what the provenance says of them.
  NearestSolutions nearest;
  std::string start_provenance;
  // A retrieval model's bank: the x_nn (and y_nn) of every guess, drawn as nearest draws them.
  NearestSolutions retrieval;
};

namespace {

/// A model attribute that older model files do not have: `fallback` when absent.
std::string attr_or(const ModelFile& m, const std::string& key, const std::string& fallback) {
  const auto it = m.attrs.find(key);
  return it == m.attrs.end() ? fallback : it->second;
}

/// The architecture attributes of a dm / cdm model file, checked (InvalidInput names the file).
void read_arch(const ModelFile& m, const std::string& path, Arch& a) {
  a.hidden = std::stoi(m.attr("hidden"));
  a.blocks = std::stoi(m.attr("blocks"));
  a.embed = std::stoi(m.attr("embed"));
  a.diffusion_steps = std::stoi(m.attr("diffusion_steps"));
  a.prediction = attr_or(m, "prediction", "eps");
  if (std::find(std::begin(kPredictions), std::end(kPredictions), a.prediction) ==
      std::end(kPredictions))
    throw InvalidInput("model " + path + ": prediction '" + a.prediction +
                       "' is none of eps, x0, v (a model of another diffusolve version?)");
  const std::string r = attr_or(m, "retrieval", "off");
  if (r != "off" && r != "on")
    throw InvalidInput("model " + path + ": retrieval '" + r + "', expected off or on");
  a.retrieval = r == "on";
  a.denoiser = attr_or(m, "denoiser", "mlp");
  if (a.denoiser != "mlp" && a.denoiser != "unet")
    throw InvalidInput("model " + path + ": denoiser '" + a.denoiser + "', expected mlp or unet");
  if (a.denoiser != "unet") return;
  a.unet_width = std::stoi(m.attr("unet_width"));
  a.unet_blocks = std::stoi(m.attr("unet_blocks"));
  a.unet_mults = m.attr("unet_mults");
  const std::string theirs = m.attr("sequence_layout");
  if (a.layout.empty())
    throw InvalidInput("model " + path + ": a U-Net over the sequence layout (" + theirs +
                       ") of its task, and this task declares no sequence layout");
  if (theirs != a.layout)
    throw InvalidInput("model " + path + ": a U-Net over the sequence layout (" + theirs +
                       "), this task's is (" + a.layout + ")");
}

}  // namespace

DiffusionGenerator::DiffusionGenerator(bool constrained)
    : constrained_(constrained), impl_(std::make_unique<Impl>()) {
  std::vector<OptionSpec> specs = {
      {"model", OptionType::kString, "",
       "model file (HDF5, from dsrun train); empty: the shipped default <task>/" +
           std::string(constrained ? "cdm" : "dm") + ".h5 on the data search path"},
      {"sampler",
       OptionType::kString,
       "ddim",
       "ddpm: all K diffusion steps; ddim: `steps` strided steps, stochastic unless eta = 0",
       {"ddpm", "ddim"}},
      {"steps", OptionType::kInt, "50", "DDIM steps", {}, 1, 100000},
      {"eta",
       OptionType::kDouble,
       "1",
       "DDIM's noise: 1 (the default) the DDPM posterior's variance between its strided steps "
       "(with steps >= the model's K it is the ddpm sampler); 0 deterministic DDIM "
       "(bench/results/eta.md compares them)",
       {},
       0.0,
       1.0},
      hint_option("near_optimal"),
      {"start",
       OptionType::kString,
       "noise",
       "where sampling starts: noise (pure noise at step K, the paper's) or nearest (the "
       "verified solutions of the bank's conditions nearest to y, as the generator nearest "
       "draws them, noised to step start_level * K and denoised from there with condition y: "
       "SDEdit, Meng et al. 2022; the model moves a neighbour's optimum towards y's)",
       {"noise", "nearest"}},
      {"start_level",
       OptionType::kDouble,
       "0.3",
       "start=nearest: the noise level the start is taken to, as a fraction of the K steps "
       "(1: as much noise as start=noise, the start all but forgotten); the samplers run the "
       "steps below it (ddim: that fraction of `steps`)",
       {},
       1e-6,
       1.0},
      {"start_data", OptionType::kString, "",
       "start=nearest: the bank (HDF5 dataset) the starts are drawn from; empty: the task's "
       "shipped <task>/train.h5, the data the shipped models were trained on"},
      {"candidates",
       OptionType::kInt,
       "1",
       "samples drawn per guess; the guess is the one with the least raw violation V at y "
       "(sum of max(g, 0) + |h|, core's verify()). Their sampling and V count as the guess's "
       "sampling time",
       {},
       1,
       1000},
      projection_option(),
      {"guidance",
       OptionType::kDouble,
       "1",
       "classifier-free guidance weight c: c * eps(x, k, y) + (1 - c) * eps(x, k, null) (paper "
       "code: 5; 1, the conditional model alone, halves the raw violation on our models)",
       {},
       0.0,
       100.0},
      {"retrieval_data", OptionType::kString, "",
       "retrieval models (trained with retrieval=on): the bank (HDF5 dataset of this task) whose "
       "nearest-condition optima each guess is denoised from, drawn as the generator nearest "
       "draws them; empty: the task's shipped <task>/train.h5"},
      {"threads", OptionType::kInt, "0", "LibTorch threads (0: every core)", {}, 0, 1024},
      {"device",
       OptionType::kString,
       "cpu",
       "cpu or cuda (where LibTorch has it)",
       {"cpu", "cuda"}},
      {"hidden", OptionType::kInt, "256", "training: width of the denoiser", {}, 8, 8192},
      {"blocks", OptionType::kInt, "3", "training: residual blocks (denoiser=mlp)", {}, 1, 64},
      {"denoiser",
       OptionType::kString,
       "mlp",
       "training: the denoiser's body: mlp (residual MLP blocks of width `hidden` over the whole "
       "x) or unet (a 1-D temporal U-Net over the task's sequence layout: the controls of a step "
       "as channels, the other variables through an MLP branch, y and the noise level by FiLM; "
       "bench/results/<task>/denoisers.txt compares them)",
       {"mlp", "unet"}},
      {"unet_width",
       OptionType::kInt,
       "64",
       "training, denoiser=unet: channels of the first level",
       {},
       4,
       4096},
      {"unet_mults", OptionType::kString, "1,2,4",
       "training, denoiser=unet: channel multiplier of each level (the sequence is halved "
       "between levels)"},
      {"unet_blocks",
       OptionType::kInt,
       "1",
       "training, denoiser=unet: residual blocks per level and direction",
       {},
       1,
       16},
      {"diffusion_steps", OptionType::kInt, "500", "training: K", {}, 2, 100000},
      {"p_uncond", OptionType::kDouble, "0.1", "training: condition dropout", {}, 0.0, 1.0},
      {"ema",
       OptionType::kDouble,
       "0.999",
       "training: EMA decay of the weights (0: none, the trained weights are the model)",
       {},
       0.0,
       0.999999},
      {"prediction",
       OptionType::kString,
       "eps",
       "training: what the denoiser predicts: eps (the noise, the paper's), x0 (the clean "
       "sample) or v (alpha_bar^1/2 eps - (1 - alpha_bar)^1/2 x0, Salimans & Ho 2022); a model "
       "samples with the one it was trained with",
       {"eps", "x0", "v"}},
      {"loss_weight",
       OptionType::kString,
       "uniform",
       "training: the weight of each noise level in the diffusion loss: uniform (the plain mean "
       "squared error of the prediction) or min_snr (min(SNR, min_snr_gamma) on the x0 error, "
       "expressed in the prediction's own terms)",
       {"uniform", "min_snr"}},
      {"min_snr_gamma",
       OptionType::kDouble,
       "5",
       "training: gamma of loss_weight=min_snr",
       {},
       1e-6,
       1e6},
      {"retrieval",
       OptionType::kString,
       "off",
       "training: on: the denoiser also receives an optimum x_nn of a nearby training condition "
       "y_nn and denoises the residual from it to this condition's optimum; each row is paired "
       "with the nearest-in-x optimum of one of its neighbouring conditions, its own condition "
       "left out (sampling then draws x_nn from retrieval_data as nearest draws its guesses)",
       {"off", "on"}},
      {"retrieval_pool",
       OptionType::kInt,
       "200",
       "training, retrieval=on: a row's neighbouring conditions are the nearest ones (its own "
       "left out) whose solutions fill the first retrieval_pool of them, as nearest's pool "
       "for that many guesses, at most 64 conditions; each update picks one of them at "
       "random",
       {},
       1,
       1000000},
  };
  specs.push_back(x_range_option());
  specs.push_back({"init", OptionType::kString, "",
                   "training: start from the weights of this dm or cdm model file (same task and "
                   "architecture), e.g. a cdm fine-tuned from a dm"});
  if (constrained) {
    specs.push_back({"violation_grad_cap",
                     OptionType::kDouble,
                     "1",
                     "training: the gradient of lambda * L_vio is scaled down to at most this "
                     "multiple of the norm of the gradient of L_diff (0: no cap, the plain sum)",
                     {},
                     0.0,
                     1e12});
    specs.push_back({"violation_schedule",
                     OptionType::kString,
                     "inverse_k",
                     "training: the weight of V(x0_hat) at noise level k of K: inverse_k (1/k, the "
                     "paper's), alpha_bar (the signal fraction alpha_bar_k: x0_hat is reliable "
                     "only when it is near 1) or low_noise (1 for k <= K/10, else 0)",
                     {"inverse_k", "alpha_bar", "low_noise"}});
    specs.push_back({"violation_rows",
                     OptionType::kDouble,
                     "1",
                     "training: the expected fraction of a batch's rows (those that kept their "
                     "condition) whose V is computed: row i with probability p_i = min(1, c w_i) "
                     "for its violation_schedule weight w_i, its term weighted by w_i / p_i, an "
                     "unbiased estimate of L_vio (ds::violation_row_probabilities); the low-noise "
                     "rows, which carry most of the weight, are always computed. 1: every row. "
                     "cr3bp: V is about 80% of an update's time",
                     {},
                     1e-6,
                     1.0});
    specs.push_back({"violation_source",
                     OptionType::kString,
                     "task",
                     "training: what computes V: task (the plugin's own double-precision "
                     "constraints and sparse Jacobian, row by row: exact, no companion needed; "
                     "cr3bp 16x cheaper per update, two_car and quadrotor within 20%: "
                     "bench/violation_source.sh) or companion (the task's LibTorch companion, "
                     "its constraint templates on tensors)",
                     {"task", "companion"}});
    specs.push_back({"violation_task_options", OptionType::kString, "{}",
                     "training: JSON object of task options for the task that computes V (the "
                     "plugin or its companion, violation_source), applied after the dataset's "
                     "(e.g. {\"fixed_steps\":20} for a cheaper cr3bp rollout)"});
  }
  options_ = OptionSet(std::move(specs));
}

DiffusionGenerator::~DiffusionGenerator() = default;

std::string DiffusionGenerator::provenance() const {
  if (impl_->model_path.empty()) return {};
  return "model " + impl_->model_path + " sha256 " + impl_->model_sha + impl_->start_provenance;
}

StartHint DiffusionGenerator::hint() const {
  return hint_from(options_);
}

void DiffusionGenerator::prepare(const Task& task) {
  std::string path;
  const ModelFile m = load_model_for(options_, name(), task, &path);
  Impl& s = *impl_;
  s.arch.set_task(task);
  read_arch(m, path, s.arch);
  set_threads(static_cast<int>(options_.get_int("threads")));
  s.net = Denoiser(s.arch);
  load_module(*s.net, m, "net.", path);
  s.norm = Normaliser::from_model(m, path);
  s.net->eval();
  s.sched = std::make_unique<Schedule>(s.arch.diffusion_steps);
  s.model_path = path;
  s.model_sha = sha256_file(path);
  s.loaded_for = task.name();
  s.nearest = NearestSolutions();
  s.start_provenance.clear();
  if (options_.get_string("start") == "nearest" && !s.arch.retrieval) {
    const SolutionBank bank =
        open_solution_bank(task, options_.get_string("start_data"), name(), "start_data");
    s.nearest = NearestSolutions(bank.data);
    s.start_provenance = "; start nearest, level " + options_.get_string("start_level") +
                         ", dataset " + bank.path + " sha256 " + sha256_file(bank.path);
  }
  s.retrieval = NearestSolutions();
  if (s.arch.retrieval) {
    const SolutionBank bank =
        open_solution_bank(task, options_.get_string("retrieval_data"), name(), "retrieval_data");
    s.retrieval = NearestSolutions(bank.data);
    s.start_provenance +=
        "; retrieval from dataset " + bank.path + " sha256 " + sha256_file(bank.path);
    if (options_.get_string("start") == "nearest")
      s.start_provenance +=
          "; start nearest (the retrieved optimum), level " + options_.get_string("start_level");
  }
}

Mat DiffusionGenerator::generate(const Task& task, const Vec& y, int count, std::uint64_t seed) {
  if (count < 0) throw InvalidInput("generator '" + name() + "': count must be >= 0");
  GuessRequest r{y, count, seed, {}};
  for (int i = 0; i < count; ++i) r.rows.push_back(i);
  return compute_rows(task, {r}).front();
}

// Each request's noise is drawn from its own seed, count x n as for all its rows, so a row does
// not depend on which rows or which other conditions are asked with it; the network then runs
// once per step on the asked rows of every request together.
// candidates = C > 1: candidate j of a request is the request again with seed
// derive_seed(seed, kCandidateStream + j) (j = 0: the seed itself), every candidate's rows the
// asked ones, so that a guess still depends only on its condition, seed and index; each row keeps
// the candidate with the least V at y (core's verify(), NaN as +inf; ties: the earlier).
std::vector<Mat> DiffusionGenerator::compute_rows(const Task& task,
                                                  const std::vector<GuessRequest>& requests) {
  const int C = static_cast<int>(options_.get_int("candidates"));
  const int P = static_cast<int>(options_.get_int("project"));
  // project > 0: each guess (after the choice among candidates) is moved towards feasibility.
  const auto projected = [&](std::vector<Mat> rows) {
    for (std::size_t i = 0; i < requests.size(); ++i) project_rows(task, requests[i].y, rows[i], P);
    return rows;
  };
  if (C <= 1) return projected(sample_rows(task, requests));
  constexpr std::uint64_t kCandidateStream = 0xca4d1da7e0000000ull;
  std::vector<GuessRequest> all;
  for (const GuessRequest& r : requests)
    for (int j = 0; j < C; ++j) {
      GuessRequest c = r;
      if (j > 0) c.seed = derive_seed(r.seed, kCandidateStream + static_cast<std::uint64_t>(j));
      all.push_back(std::move(c));
    }
  const std::vector<Mat> got = sample_rows(task, all);
  const auto violation = [&](const Vec& y, const Vec& x) {
    const double v = verify(task, y, x).violation;
    return std::isfinite(v) ? v : std::numeric_limits<double>::infinity();
  };
  std::vector<Mat> out;
  for (std::size_t i = 0; i < requests.size(); ++i) {
    const Vec& y = requests[i].y;
    Mat best = got[i * static_cast<std::size_t>(C)];
    std::vector<double> bv(static_cast<std::size_t>(best.rows()));
    for (Eigen::Index r = 0; r < best.rows(); ++r)
      bv[static_cast<std::size_t>(r)] = violation(y, best.row(r).transpose());
    for (int j = 1; j < C; ++j) {
      const Mat& cand = got[i * static_cast<std::size_t>(C) + static_cast<std::size_t>(j)];
      for (Eigen::Index r = 0; r < cand.rows(); ++r) {
        const double v = violation(y, cand.row(r).transpose());
        if (v < bv[static_cast<std::size_t>(r)]) {
          bv[static_cast<std::size_t>(r)] = v;
          best.row(r) = cand.row(r);
        }
      }
    }
    out.push_back(std::move(best));
  }
  return projected(std::move(out));
}

std::vector<Mat> DiffusionGenerator::sample_rows(const Task& task,
                                                 const std::vector<GuessRequest>& requests) {
  Impl& s = *impl_;
  if (!s.net) throw InvalidInput("generator '" + name() + "': prepare() was not called");
  int b = 0;  // rows computed, over all requests
  for (const GuessRequest& r : requests) b += static_cast<int>(r.rows.size());
  std::vector<Mat> out;
  if (b == 0) {
    for (std::size_t i = 0; i < requests.size(); ++i) out.emplace_back(0, task.num_variables());
    return out;
  }
  torch::NoGradGuard no_grad;
  const torch::Device device = pick_device(options_.get_string("device"));
  s.net->to(device);
  const int n = s.arch.n, K = s.arch.diffusion_steps;
  std::vector<at::Generator> gens;
  std::vector<torch::Tensor> picks, conds;
  for (const GuessRequest& r : requests) {
    gens.push_back(make_generator(r.seed));
    picks.push_back(
        torch::tensor(std::vector<std::int64_t>(r.rows.begin(), r.rows.end()), torch::kLong));
    conds.push_back(s.norm.condition(r.y).unsqueeze(0).expand(
        {static_cast<std::int64_t>(r.rows.size()), std::max(s.arch.k, 1)}));
  }
  // One draw of noise for every request: its count x n, its asked rows kept.
  const auto draw = [&] {
    std::vector<torch::Tensor> z;
    for (std::size_t i = 0; i < requests.size(); ++i)
      z.push_back(torch::randn({requests[i].count, n}, gens[i],
                               torch::TensorOptions().dtype(torch::kFloat32))
                      .index_select(0, picks[i]));
    return torch::cat(z, 0).to(device);
  };
  const double c = options_.get_double("guidance");
  torch::Tensor yn = torch::cat(conds, 0);
  // Retrieval models: each asked row's x_nn and y_nn, drawn as nearest draws its guesses; the
  // condition input is [y, y - y_nn] and the state is the residual (x - x_nn) / scale.
  torch::Tensor xnn, scale;
  if (s.arch.retrieval) {
    if (s.retrieval.conditions() == 0)
      throw InvalidInput("generator '" + name() + "': a retrieval model has no bank (prepare())");
    std::vector<torch::Tensor> xs, ys;
    for (const GuessRequest& r : requests) {
      Mat nbc;
      const Mat nb = s.retrieval.draw(r.y, r.count, 0, r.seed, name(), nbc);
      RowMat rx(static_cast<Eigen::Index>(r.rows.size()), n),
          ry(static_cast<Eigen::Index>(r.rows.size()), nbc.cols());
      for (std::size_t i = 0; i < r.rows.size(); ++i) {
        rx.row(static_cast<Eigen::Index>(i)) = nb.row(r.rows[i]);
        ry.row(static_cast<Eigen::Index>(i)) = nbc.row(r.rows[i]);
      }
      xs.push_back(torch::from_blob(rx.data(), {rx.rows(), rx.cols()},
                                    torch::TensorOptions().dtype(torch::kFloat64))
                       .clone());
      ys.push_back(torch::from_blob(ry.data(), {ry.rows(), ry.cols()},
                                    torch::TensorOptions().dtype(torch::kFloat64))
                       .clone());
    }
    xnn = s.norm.x_to_unit(torch::cat(xs, 0).to(torch::kFloat32)).clamp(-1, 1).to(device);
    const torch::Tensor ynn = s.norm.y_to_unit(torch::cat(ys, 0).to(torch::kFloat32)).to(device);
    yn = torch::cat({yn.to(device), yn.to(device) - ynn}, 1);
    scale = s.net->res_scale.unsqueeze(0);
  }
  torch::Tensor y2 = torch::cat({yn, yn}, 0).to(device);
  torch::Tensor drop =
      torch::cat({torch::zeros({b}, torch::kBool), torch::ones({b}, torch::kBool)}).to(device);
  // The start: pure noise at step K, or (start=nearest) each request's nearest-condition
  // solutions, its asked rows, noised to step T (a retrieval model: its x_nn, residual 0).
  const bool from_nearest = options_.get_string("start") == "nearest";
  const int T =
      from_nearest
          ? std::clamp(static_cast<int>(std::llround(options_.get_double("start_level") * K)), 1, K)
          : K;
  torch::Tensor x = draw();
  if (from_nearest) {
    const double abt = s.sched->alpha_bar[T - 1].item<double>();
    if (s.arch.retrieval) {
      x = std::sqrt(1 - abt) * x;
    } else {
      if (s.nearest.conditions() == 0)
        throw InvalidInput("generator '" + name() + "': start=nearest has no bank (prepare())");
      std::vector<torch::Tensor> starts;
      for (const GuessRequest& r : requests) {
        const Mat nb = s.nearest.draw(r.y, r.count, 0, r.seed, name());
        RowMat rows(static_cast<Eigen::Index>(r.rows.size()), n);
        for (std::size_t i = 0; i < r.rows.size(); ++i)
          rows.row(static_cast<Eigen::Index>(i)) = nb.row(r.rows[i]);
        starts.push_back(torch::from_blob(rows.data(), {rows.rows(), rows.cols()},
                                          torch::TensorOptions().dtype(torch::kFloat64))
                             .clone());
      }
      const torch::Tensor x0 =
          s.norm.x_to_unit(torch::cat(starts, 0).to(torch::kFloat32)).clamp(-1, 1).to(device);
      x = std::sqrt(abt) * x0 + std::sqrt(1 - abt) * x;
    }
  }
  // The state's x0 clipped to the box: [-1, 1], or for a residual the residual whose x is.
  const auto clip = [&](const torch::Tensor& x0) {
    if (!s.arch.retrieval) return x0.clamp(-1, 1);
    return ((xnn + scale * x0).clamp(-1, 1) - xnn) / scale;
  };
  const torch::Tensor xnn2 = s.arch.retrieval ? torch::cat({xnn, xnn}, 0) : torch::Tensor();
  const auto pred_at = [&](const torch::Tensor& xt, int t) {
    torch::Tensor o;
    if (c == 1.0) {  // the conditional estimate alone: half the work
      torch::Tensor tt =
          torch::full({b}, t - 1, torch::TensorOptions().dtype(torch::kLong)).to(device);
      o = s.net->forward(s.arch.retrieval ? torch::cat({xt, xnn}, 1) : xt, tt, y2.narrow(0, 0, b),
                         drop.narrow(0, 0, b));
    } else {
      torch::Tensor tt =
          torch::full({2 * b}, t - 1, torch::TensorOptions().dtype(torch::kLong)).to(device);
      torch::Tensor x2 = torch::cat({xt, xt}, 0);
      torch::Tensor e =
          s.net->forward(s.arch.retrieval ? torch::cat({x2, xnn2}, 1) : x2, tt, y2, drop);
      auto parts = e.chunk(2, 0);
      o = c * parts[0] + (1.0 - c) * parts[1];
    }
    const double abt = s.sched->alpha_bar[t - 1].item<double>();
    Prediction p = interpret(s.arch.prediction, o, xt, abt);
    p.x0 = clip(p.x0);
    p.eps = (xt - std::sqrt(abt) * p.x0) / std::sqrt(1 - abt);
    return p;
  };
  if (options_.get_string("sampler") == "ddpm") {
    x = sample_ddpm(x, *s.sched, T, pred_at, draw);
  } else {
    const int steps = std::min<int>(static_cast<int>(options_.get_int("steps")), K);
    const int S =
        std::clamp(static_cast<int>(std::llround(static_cast<double>(steps) * T / K)), 1, T);
    x = sample_ddim(x, *s.sched, T, S, pred_at, options_.get_double("eta"), draw);
  }
  if (s.arch.retrieval) x = xnn + scale * x;
  const Mat all = s.norm.to_box(x.clamp(-1, 1).to(torch::kCPU), task);
  Eigen::Index at = 0;
  for (const GuessRequest& r : requests) {
    const auto rows = static_cast<Eigen::Index>(r.rows.size());
    out.push_back(all.middleRows(at, rows));
    at += rows;
  }
  return out;
}

namespace {

/// Retrieval pairs: for each query row, the bank rows of its neighbouring conditions that it is
/// paired with (index (M, R), rows of the bank; columns past count[i] repeat the first).
struct Neighbours {
  torch::Tensor index;  // (M, R) long
  torch::Tensor count;  // (M) long, >= 1
};

/// Each query row (qx, qy: unit box) paired with the bank (bx, by): its condition's neighbours
/// are the bank's conditions nearest in y (Euclidean on the unit box; a condition equal to the
/// query's left out) whose solutions fill the first `pool`, as NearestSolutions::draw fills
/// its pool; in each, the row is paired with the solution nearest to it in x (the same mode).
Neighbours pair_neighbours(const torch::Tensor& qx, const torch::Tensor& qy,
                           const torch::Tensor& bx, const torch::Tensor& by, int pool) {
  constexpr int kMaxNeighbours = 64;
  const auto [bc, binv, bcount] = torch::unique_dim(by, 0, true, true, true);
  const torch::Tensor border = std::get<1>(torch::sort(binv, true, 0, false));
  const torch::Tensor boff = torch::cat({torch::zeros({1}, torch::kLong), bcount.cumsum(0)});
  const auto [qc, qinv, qcount] = torch::unique_dim(qy, 0, true, true, true);
  const torch::Tensor qorder = std::get<1>(torch::sort(qinv, true, 0, false));
  const torch::Tensor qoff = torch::cat({torch::zeros({1}, torch::kLong), qcount.cumsum(0)});
  const std::int64_t M = qx.size(0);
  Neighbours nb{torch::zeros({M, kMaxNeighbours}, torch::kLong), torch::zeros({M}, torch::kLong)};
  const auto bo = boff.accessor<std::int64_t, 1>();
  const auto qo = qoff.accessor<std::int64_t, 1>();
  for (std::int64_t u = 0; u < qc.size(0); ++u) {
    const torch::Tensor d = (bc - qc[u].unsqueeze(0)).pow(2).sum(1);
    const torch::Tensor order = std::get<1>(torch::sort(d, true, 0, false));
    const torch::Tensor qrows = qorder.slice(0, qo[u], qo[u + 1]);
    const torch::Tensor q = qx.index_select(0, qrows);
    std::int64_t filled = 0;
    int r = 0;
    for (std::int64_t i = 0; i < order.size(0) && filled < pool && r < kMaxNeighbours; ++i) {
      const std::int64_t j = order[i].item<std::int64_t>();
      if (d[j].item<double>() < 1e-12) continue;  // the row's own condition
      const torch::Tensor brows = border.slice(0, bo[j], bo[j + 1]);
      const torch::Tensor best = torch::cdist(q, bx.index_select(0, brows)).argmin(1);
      nb.index.index_put_({qrows, r}, brows.index_select(0, best));
      filled += bo[j + 1] - bo[j];
      ++r;
    }
    if (r == 0)
      throw InvalidInput(
          "--generator-opt retrieval=on: the training data (--data) have a single condition: "
          "no neighbouring condition to pair a row with");
    nb.count.index_fill_(0, qrows, r);
    for (int c = r; c < kMaxNeighbours; ++c)
      nb.index.index_put_({qrows, c}, nb.index.index({qrows, 0}));
  }
  return nb;
}

/// One rank per row, drawn uniformly among its count: the paired bank rows (M).
torch::Tensor pick_neighbour(const Neighbours& nb, const torch::Tensor& rows, at::Generator& g) {
  const torch::Tensor c = nb.count.index_select(0, rows);
  const torch::Tensor r =
      (torch::rand({rows.size(0)}, g, torch::TensorOptions().dtype(torch::kFloat64)) *
       c.to(torch::kFloat64))
          .floor()
          .to(torch::kLong)
          .clamp_max(c - 1);
  return nb.index.index_select(0, rows).gather(1, r.unsqueeze(1)).squeeze(1);
}

/// The denoiser's inputs and its state's clean value for clean unit-box rows x (B, n) with
/// conditions y (B, k): plain, x itself; retrieval, the residual from the paired x_nn.
struct Inputs {
  torch::Tensor x0;    // the state's clean value (x, or (x - x_nn) / scale)
  torch::Tensor cond;  // y, or [y, y - y_nn]
  torch::Tensor xnn;   // retrieval: x_nn (B, n)
};

/// x0-reconstruction error of a denoiser at noise levels (fractions of its K steps), over
/// unit-box rows x with inputs `in`: RMS over rows and variables of |x0_hat - x| on [-1, 1],
/// x0_hat clipped to the box, noise seeded by `seed`, the condition kept.
std::vector<double> x0_errors(DenoiserImpl& net, const Arch& arch, const torch::Tensor& ab,
                              const torch::Tensor& x, const Inputs& in,
                              const std::vector<double>& levels, std::uint64_t seed) {
  torch::NoGradGuard ng;
  std::vector<double> out;
  const auto B = x.size(0);
  const torch::Tensor keep = torch::zeros({B}, torch::kBool).to(x.device());
  for (std::size_t l = 0; l < levels.size(); ++l) {
    at::Generator g = make_generator(derive_seed(seed, 0x1e7e1ull + l));
    const int t = std::clamp(static_cast<int>(std::llround(levels[l] * arch.diffusion_steps)), 1,
                             arch.diffusion_steps);
    const torch::Tensor abt = ab[t - 1];
    const torch::Tensor eps = torch::randn(in.x0.sizes(), g, torch::TensorOptions()).to(x.device());
    const torch::Tensor xt = abt.sqrt() * in.x0 + (1 - abt).sqrt() * eps;
    const torch::Tensor tt = torch::full({B}, t - 1, torch::kLong).to(x.device());
    const torch::Tensor o =
        net.forward(arch.retrieval ? torch::cat({xt, in.xnn}, 1) : xt, tt, in.cond, keep);
    torch::Tensor x0 = interpret(arch.prediction, o, xt, abt).x0;
    if (arch.retrieval) x0 = in.xnn + net.res_scale.unsqueeze(0) * x0;
    out.push_back(std::sqrt((x0.clamp(-1, 1) - x).pow(2).mean().item<double>()));
  }
  return out;
}

/// The levels the precision figures are reported at (fractions of K).
const std::vector<double>& precision_levels() {
  static const std::vector<double> levels = {0.01, 0.05, 0.1, 0.3, 0.6, 1.0};
  return levels;
}

/// One dm / cdm training (DiffusionGenerator::train): its settings, the networks (trained and
/// EMA), the optimiser, and the minibatch step; run() hands them to run_training.
class DiffusionTrainer {
 public:
  DiffusionTrainer(const OptionSet& o, bool constrained, const Task& task, const TrainRequest& req)
      : o_(o),
        constrained_(constrained),
        gen_(constrained ? "cdm" : "dm"),
        task_(task),
        req_(req),
        data_(
            load_training_data(req.data, task, req.validation, req.seed, o.get_string("x_range"))),
        device_(torch::kCPU) {
    arch_.set_task(task);
    arch_.hidden = static_cast<int>(o.get_int("hidden"));
    arch_.blocks = static_cast<int>(o.get_int("blocks"));
    arch_.diffusion_steps = static_cast<int>(o.get_int("diffusion_steps"));
    arch_.prediction = o.get_string("prediction");
    arch_.retrieval = o.get_string("retrieval") == "on";
    arch_.denoiser = o.get_string("denoiser");
    arch_.unet_width = static_cast<int>(o.get_int("unet_width"));
    arch_.unet_blocks = static_cast<int>(o.get_int("unet_blocks"));
    arch_.unet_mults = o.get_string("unet_mults");
    loss_weight_ = o.get_string("loss_weight");
    min_snr_gamma_ = o.get_double("min_snr_gamma");
    retrieval_pool_ = static_cast<int>(o.get_int("retrieval_pool"));
    p_uncond_ = o.get_double("p_uncond");
    ema_decay_ = o.get_double("ema");
    epochs_ = req.epochs > 0 ? req.epochs : 200;
    // cdm's default batch is the dm's: at 1024 a cdm made a quarter of the dm's updates per
    // epoch, which made quadrotor's cdm worse than its dm
    // (bench/results/quadrotor/cdm_violation_*).
    batch_ = req.batch > 0 ? req.batch : 256;
    lr_ = req.lr > 0 ? req.lr : 1e-3;
    lambda_ = constrained ? (req.lambda >= 0 ? req.lambda : 1.0) : 0.0;
    grad_cap_ = constrained ? o.get_double("violation_grad_cap") : 0.0;
    vio_rows_ = constrained ? o.get_double("violation_rows") : 1.0;
    vio_schedule_ = constrained ? o.get_string("violation_schedule") : std::string();
    init_ = o.get_string("init");
    set_threads(req.threads);
    device_ = pick_device(req.device);
    if (constrained) load_companion();
    torch::manual_seed(static_cast<std::uint64_t>(req.seed));
    net_ = Denoiser(arch_);
    ema_ = Denoiser(arch_);
    net_->to(device_);
    ema_->to(device_);
    if (!init_.empty()) load_init();
    if (arch_.retrieval) pair_rows();
    copy_parameters(*net_, *ema_);
    opt_ = std::make_unique<torch::optim::Adam>(net_->parameters(), torch::optim::AdamOptions(lr_));
    ab_ = Schedule(arch_.diffusion_steps).alpha_bar.to(device_);
    hyper_ = hyper_text();
    vx_ = data_.val_x.to(device_);
    vy_ = data_.val_y.to(device_);
    if (arch_.retrieval) {  // the pairs' rows stay on the CPU (pick_neighbour reads them there)
      bank_x_ = bank_x_.to(device_);
      bank_y_ = bank_y_.to(device_);
      scale_ = scale_.to(device_);
      if (val_in_.x0.defined())
        val_in_ = {val_in_.x0.to(device_), val_in_.cond.to(device_), val_in_.xnn.to(device_)};
    }
    data_.train_x = data_.train_x.to(device_);
    data_.train_y = data_.train_y.to(device_);
  }

  void run(const TrainProgressFn& progress) {
    TrainHooks hooks;
    hooks.parts = constrained_
                      ? std::vector<std::string>{"diffusion_loss", "violation_loss", "weight"}
                      : std::vector<std::string>{"diffusion_loss"};
    hooks.step = [this](const torch::Tensor& x0, const torch::Tensor& y, at::Generator& g) {
      return step(x0, y, g);
    };
    hooks.validate = [this] { return validate(); };
    for (double l : precision_levels()) {
      char name[48];
      std::snprintf(name, sizeof name, "val_x0_rmse_%g", l);
      hooks.validation_parts.emplace_back(name);
    }
    if (arch_.retrieval) hooks.validation_parts.emplace_back("val_lookup_rmse");
    hooks.validate_parts = [this] { return validate_parts(); };
    hooks.make_file = [this](bool checkpoint, int epoch) { return make_file(checkpoint, epoch); };
    hooks.restore = [this](const ModelFile& c, const std::string& path) { restore(c, path); };
    run_training(req_, data_, gen_, task_.name(), hyper_, epochs_, batch_, hooks, progress);
    if (nonfinite_rows_ > 0 || skipped_updates_ > 0)
      std::fprintf(stderr,
                   "cdm: %lld rows with a non-finite V were left out of L_vio; %lld updates with "
                   "a non-finite gradient were skipped\n",
                   nonfinite_rows_, skipped_updates_);
  }

 private:
  // Forward process q(x_t | x_0): a step t in 1..K per row, the noise, alpha_bar_t and x_t.
  struct Noised {
    torch::Tensor t, eps, abt, xt;
  };

  /// cdm: what computes V (violation_source): the task's LibTorch companion, or a second
  /// instance of the task plugin itself; with the dataset's and the generator's task options.
  void load_companion() {
    if (req_.task_plugin.empty())
      throw InvalidInput("generator 'cdm' needs the task plugin's path (for V)");
    const std::string source = o_.get_string("violation_source");
    vio_source_ = source;
    Task* t = nullptr;
    if (source == "companion") {
      tt_ = load_torch_task(req_.task_plugin);
      t = &tt_->task();
    } else {
      vio_task_ = load_task(req_.task_plugin);
      t = vio_task_.get();
    }
    apply_json_options(*t, data_.info.task_options, "dataset " + req_.data + " task_options");
    apply_json_options(*t, o_.get_string("violation_task_options"),
                       "--generator-opt violation_task_options");
    if (vio_task_) task_violation_ = std::make_unique<TaskViolation>(*vio_task_);
  }

  torch::Tensor violation_of(const torch::Tensor& x, const torch::Tensor& y) const {
    return tt_ ? tt_->violation(x, y) : (*task_violation_)(x, y);
  }

  /// retrieval=on: pairs every training and validation row with the optima of its neighbouring
  /// conditions among the training rows (the bank), sets the residual scale (RMS per variable
  /// of x - x_nn over a random pairing, at least 1e-3) and appends each training row's index
  /// to its x (run_training's minibatches carry it to step()).
  void pair_rows() {
    if (arch_.k == 0) throw InvalidInput("--generator-opt retrieval=on: the task has no condition");
    bank_x_ = data_.train_x.clone();
    bank_y_ = data_.train_y.clone();
    train_nb_ = pair_neighbours(bank_x_, bank_y_, bank_x_, bank_y_, retrieval_pool_);
    at::Generator g = make_generator(derive_seed(req_.seed, 0x5ca1eull));
    const torch::Tensor all = torch::arange(bank_x_.size(0), torch::kLong);
    const torch::Tensor r = bank_x_ - bank_x_.index_select(0, pick_neighbour(train_nb_, all, g));
    scale_ = r.pow(2).mean(0).sqrt().clamp_min(1e-3);
    {
      torch::NoGradGuard ng;
      net_->res_scale.copy_(scale_);
      ema_->res_scale.copy_(scale_);
    }
    data_.train_x = torch::cat({data_.train_x, all.to(torch::kFloat32).unsqueeze(1)}, 1);
    if (data_.val_x.size(0) > 0) {
      const Neighbours vnb =
          pair_neighbours(data_.val_x, data_.val_y, bank_x_, bank_y_, retrieval_pool_);
      at::Generator gv = make_generator(derive_seed(req_.seed, 0x7a1ull));
      val_in_ = inputs(data_.val_x, data_.val_y,
                       pick_neighbour(vnb, torch::arange(data_.val_x.size(0), torch::kLong), gv));
    }
  }

  /// The denoiser's inputs for unit rows x, y: as they are, or paired with bank rows `nb`.
  Inputs inputs(const torch::Tensor& x, const torch::Tensor& y, const torch::Tensor& nb) const {
    if (!arch_.retrieval) return {x, y, {}};
    const torch::Tensor xnn = bank_x_.index_select(0, nb.to(bank_x_.device()));
    const torch::Tensor ynn = bank_y_.index_select(0, nb.to(bank_y_.device()));
    return {(x - xnn) / scale_.unsqueeze(0), torch::cat({y, y - ynn}, 1), xnn};
  }

  /// The diffusion loss of outputs `out` for clean states x0 noised as q: the mean squared error
  /// of the prediction, each row weighted by loss_weight.
  torch::Tensor diffusion_loss(const torch::Tensor& out, const torch::Tensor& x0, const Noised& q,
                               bool weighted) const {
    const torch::Tensor target = target_of(arch_.prediction, x0, q.eps, q.abt);
    if (!weighted || loss_weight_ != "min_snr") return torch::mse_loss(out, target);
    const torch::Tensor per = (out - target).pow(2).mean(1);
    return (min_snr_weight(arch_.prediction, q.abt.squeeze(1), min_snr_gamma_) * per).mean();
  }

  /// Both the trained and the averaged weights start from the given model's (EMA) weights.
  void load_init() {
    const ModelFile m = read_model_file(init_, {}, task_.name());
    const std::string g = m.attr("generator");
    if (g != "dm" && g != "cdm")
      throw InvalidInput("--generator-opt init=" + init_ + ": a " + g +
                         " model, expected a dm or cdm model");
    const std::pair<const char*, std::string> dims[] = {
        {"hidden", std::to_string(arch_.hidden)},
        {"blocks", std::to_string(arch_.blocks)},
        {"embed", std::to_string(arch_.embed)},
        {"diffusion_steps", std::to_string(arch_.diffusion_steps)},
        {"prediction", arch_.prediction},
        {"retrieval", arch_.retrieval ? "on" : "off"},
        {"denoiser", arch_.denoiser},
        {"unet", arch_.unet_text()}};
    Arch theirs = arch_;
    read_arch(m, init_, theirs);
    const std::string got[] = {m.attr("hidden"),  m.attr("blocks"),
                               m.attr("embed"),   m.attr("diffusion_steps"),
                               theirs.prediction, theirs.retrieval ? "on" : "off",
                               theirs.denoiser,   theirs.unet_text()};
    for (std::size_t i = 0; i < std::size(dims); ++i)
      if (got[i] != dims[i].second)
        throw InvalidInput("--generator-opt init=" + init_ + ": " + dims[i].first + " = " + got[i] +
                           ", this training uses " + dims[i].second);
    load_module(*net_, m, "net.", init_);
    data_.renormalise(Normaliser::from_model(m, init_));  // the weights' unit box
  }

  std::string hyper_text() const {
    nlohmann::json hyper = {{"epochs", epochs_},
                            {"batch", batch_},
                            {"lr", lr_},
                            {"lambda", lambda_},
                            {"hidden", arch_.hidden},
                            {"blocks", arch_.blocks},
                            {"embed", arch_.embed},
                            {"diffusion_steps", arch_.diffusion_steps},
                            {"p_uncond", p_uncond_},
                            {"ema", ema_decay_},
                            {"seed", req_.seed},
                            {"validation", req_.validation},
                            {"x_range", o_.get_string("x_range")},
                            {"dataset_sha256", data_.sha256}};
    if (constrained_) {
      hyper["violation_task_options"] = o_.get_string("violation_task_options");
      hyper["violation_grad_cap"] = grad_cap_;
      hyper["violation_schedule"] = vio_schedule_;
      hyper["violation_source"] = vio_source_;
      // (only when subsampled: the hyperparameters of every model trained before stay the same)
      if (vio_rows_ < 1) hyper["violation_rows"] = vio_rows_;
    }
    if (!init_.empty()) hyper["init_sha256"] = sha256_file(init_);
    // (only when not the defaults: the hyperparameters of every model trained before stay)
    if (arch_.prediction != "eps") hyper["prediction"] = arch_.prediction;
    if (loss_weight_ != "uniform") {
      hyper["loss_weight"] = loss_weight_;
      hyper["min_snr_gamma"] = min_snr_gamma_;
    }
    if (arch_.denoiser == "unet") {
      hyper["denoiser"] = "unet";
      hyper["unet_width"] = arch_.unet_width;
      hyper["unet_mults"] = arch_.unet_mults;
      hyper["unet_blocks"] = arch_.unet_blocks;
    }
    if (arch_.retrieval) {
      hyper["retrieval"] = "on";
      hyper["retrieval_pool"] = retrieval_pool_;
    }
    return json_text(hyper);
  }

  ModelFile make_file(bool checkpoint, int epoch) {
    ModelFile m;
    m.attrs = model_attrs(gen_, task_, req_, data_, hyper_, epoch);
    m.attrs["hidden"] = std::to_string(arch_.hidden);
    m.attrs["blocks"] = std::to_string(arch_.blocks);
    m.attrs["embed"] = std::to_string(arch_.embed);
    m.attrs["diffusion_steps"] = std::to_string(arch_.diffusion_steps);
    m.attrs["prediction"] = arch_.prediction;
    m.attrs["retrieval"] = arch_.retrieval ? "on" : "off";
    m.attrs["denoiser"] = arch_.denoiser;
    if (arch_.denoiser == "unet") {
      m.attrs["unet_width"] = std::to_string(arch_.unet_width);
      m.attrs["unet_blocks"] = std::to_string(arch_.unet_blocks);
      m.attrs["unet_mults"] = arch_.unet_mults;
      m.attrs["sequence_layout"] = arch_.layout;
    }
    data_.norm.store(m);
    save_module(*ema_, m, "net.");  // the EMA weights are the model
    if (checkpoint) {
      save_module(*net_, m, "train.");
      save_adam(*opt_, *net_, m, "adam.");
    }
    return m;
  }

  void restore(const ModelFile& c, const std::string& path) {
    const long long per_epoch = (data_.train_x.size(0) + batch_ - 1) / batch_;
    updates_ = std::stoll(c.attr("epochs_done")) * per_epoch;
    load_module(*ema_, c, "net.", path);
    load_module(*net_, c, "train.", path);
    load_adam(*opt_, *net_, c, "adam.", path);
  }

  Noised noise(const torch::Tensor& x0, at::Generator& g) const {
    Noised q;
    q.t = torch::randint(1, arch_.diffusion_steps + 1, {x0.size(0)}, g,
                         torch::TensorOptions().dtype(torch::kLong))
              .to(device_);
    q.eps = torch::randn(x0.sizes(), g, torch::TensorOptions()).to(device_);
    q.abt = ab_.index_select(0, q.t - 1).unsqueeze(1);
    q.xt = q.abt.sqrt() * x0 + (1 - q.abt).sqrt() * q.eps;
    return q;
  }

  /// The weight of V at each kept row's noise level (violation_schedule), in double.
  torch::Tensor violation_weights(const Noised& q, const torch::Tensor& keep) const {
    const torch::Tensor tk = q.t.index_select(0, keep).to(torch::kCPU).to(torch::kFloat64);
    if (vio_schedule_ == "alpha_bar")
      return q.abt.index_select(0, keep).squeeze(1).to(torch::kCPU).to(torch::kFloat64);
    if (vio_schedule_ == "low_noise")
      return (tk <= arch_.diffusion_steps / 10.0).to(torch::kFloat64);
    return 1.0 / tk;
  }

  /// violation_rows < 1: a Poisson sample of the rows `keep` with the probabilities of
  /// ds::violation_row_probabilities; `keep` and their weights `w` become the rows drawn and
  /// w_i / p_i, so that sum w_i V_i keeps its expectation.
  void subsample_rows(torch::Tensor& keep, torch::Tensor& w, at::Generator& g) const {
    const torch::Tensor wc = w.contiguous();
    const std::vector<double> wv(wc.data_ptr<double>(), wc.data_ptr<double>() + wc.numel());
    const std::vector<double> p =
        violation_row_probabilities(wv, std::max(1.0, vio_rows_ * static_cast<double>(wv.size())));
    const torch::Tensor pt = torch::tensor(p, torch::kFloat64);
    const torch::Tensor drawn =
        (torch::rand({wc.numel()}, g).to(torch::kFloat64) < pt).nonzero().squeeze(1);
    keep = keep.index_select(0, drawn.to(keep.device()));
    w = wc.index_select(0, drawn) / pt.index_select(0, drawn);
  }

  /// L_vio of the predicted clean samples of the rows that kept their condition (undefined
  /// when there are none); `vio` gets its value.
  torch::Tensor violation_loss(const Noised& q, const torch::Tensor& x0_unit,
                               const torch::Tensor& y, const torch::Tensor& drop, at::Generator& g,
                               double& vio) {
    const torch::Tensor kept = torch::logical_not(drop).nonzero().squeeze(1);
    if (kept.numel() == 0) return {};
    torch::Tensor keep = kept;
    torch::Tensor w = violation_weights(q, keep);
    if (vio_rows_ < 1) subsample_rows(keep, w, g);
    if (keep.numel() == 0) return {};
    torch::Tensor x0_hat = x0_unit.index_select(0, keep).clamp(-1, 1);
    // V in double: a rollout (cr3bp) of a poor x0_hat loses too much in float32.
    torch::Tensor xb = data_.norm.x_from_unit(x0_hat.to(torch::kCPU)).to(torch::kFloat64);
    torch::Tensor yb =
        data_.norm.y_from_unit(y.index_select(0, keep).to(torch::kCPU)).to(torch::kFloat64);
    torch::Tensor v = violation_of(xb, yb);
    // A row whose V is not finite (a rollout through a primary) would poison every gradient
    // (0 * inf in its backward): such rows are left out of the graph altogether.
    torch::Tensor finite = torch::isfinite(v.detach());
    if (!finite.all().item<bool>()) {
      torch::Tensor ok = finite.nonzero().squeeze(1);
      nonfinite_rows_ += v.size(0) - ok.size(0);
      // The companion's rows are evaluated again without the bad ones; TaskViolation already
      // gave them a zero gradient, so selecting the others is enough.
      if (tt_)
        v = ok.numel() > 0 ? violation_of(xb.index_select(0, ok), yb.index_select(0, ok))
                           : torch::zeros({0}, xb.options());
      else
        v = v.index_select(0, ok);
      w = w.index_select(0, ok);
    }
    if (v.numel() == 0) return {};
    // Divided by every row that kept its condition, subsampled or not: the same mean.
    torch::Tensor l_vio = (w * v).sum() / static_cast<double>(kept.numel());
    vio = l_vio.item<double>();
    return l_vio;
  }

  /// Two gradients: a rollout's V (cr3bp) can have a gradient orders of magnitude above the
  /// diffusion loss's and would wipe out what the denoiser learns; its weight is capped at
  /// grad_cap x the diffusion gradient's norm. Sets the parameters' gradients; returns the weight.
  double capped_gradients(const torch::Tensor& l_diff, const torch::Tensor& l_vio) {
    double weight = lambda_;
    const std::vector<torch::Tensor> params = net_->parameters();
    const auto gd = torch::autograd::grad({l_diff}, params, {}, true, false, true);
    const auto gv =
        torch::autograd::grad({l_vio.to(torch::kFloat32)}, params, {}, false, false, true);
    double nd = 0, nv = 0;
    for (std::size_t i = 0; i < params.size(); ++i) {
      if (gd[i].defined()) nd += gd[i].pow(2).sum().item<double>();
      if (gv[i].defined()) nv += gv[i].pow(2).sum().item<double>();
    }
    nd = std::sqrt(nd);
    nv = std::sqrt(nv);
    if (nv > 0 && lambda_ * nv > grad_cap_ * nd) weight = grad_cap_ * nd / nv;
    for (std::size_t i = 0; i < params.size(); ++i) {
      torch::Tensor gsum = gd[i].defined() ? gd[i].clone() : torch::zeros_like(params[i]);
      if (gv[i].defined()) gsum += weight * gv[i];
      params[i].mutable_grad() = gsum;
    }
    return weight;
  }

  bool gradients_finite() const {
    for (const auto& p : net_->parameters())
      if (p.grad().defined() && !torch::isfinite(p.grad()).all().item<bool>()) return false;
    return true;
  }

  /// One minibatch: the diffusion loss (+ lambda L_vio for cdm), the update, the EMA.
  std::vector<double> step(const torch::Tensor& batch, const torch::Tensor& y, at::Generator& g) {
    net_->train();
    const auto B = batch.size(0);
    Inputs in;
    if (arch_.retrieval) {  // the row indices pair_rows() appended
      const torch::Tensor rows = batch.select(1, arch_.n).round().to(torch::kLong).to(torch::kCPU);
      in = inputs(batch.narrow(1, 0, arch_.n), y, pick_neighbour(train_nb_, rows, g));
    } else {
      in = inputs(batch, y, {});
    }
    const Noised q = noise(in.x0, g);
    torch::Tensor drop = (torch::rand({B}, g) < p_uncond_).to(device_);
    torch::Tensor pred = net_->forward(arch_.retrieval ? torch::cat({q.xt, in.xnn}, 1) : q.xt,
                                       q.t - 1, in.cond, drop);
    torch::Tensor l_diff = diffusion_loss(pred, in.x0, q, true);
    torch::Tensor loss = l_diff;
    torch::Tensor l_vio;
    double vio = 0;
    if (constrained_ && lambda_ > 0) {
      // The condition is never dropped in L_vio: only rows that kept it.
      torch::Tensor x0_unit = interpret(arch_.prediction, pred, q.xt, q.abt).x0;
      if (arch_.retrieval) x0_unit = in.xnn + scale_.unsqueeze(0) * x0_unit;
      l_vio = violation_loss(q, x0_unit, y, drop, g, vio);
      if (l_vio.defined()) loss = loss + lambda_ * l_vio.to(torch::kFloat32).to(device_);
    }
    opt_->zero_grad();
    double weight = lambda_;
    if (l_vio.defined() && grad_cap_ > 0)
      weight = capped_gradients(l_diff, l_vio);
    else
      loss.backward();
    // Last line of defence: a non-finite gradient (e.g. a derivative of sqrt at 0 inside a
    // rollout) skips this update instead of turning every weight into NaN.
    if (constrained_ && !gradients_finite()) {
      ++skipped_updates_;
      return std::vector<double>{l_diff.item<double>(), l_diff.item<double>(), vio, 0.0};
    }
    opt_->step();
    // EMA with the usual warm-up: the average forgets its random start within ~10 steps.
    ++updates_;
    ema_update(*net_, *ema_, std::min(ema_decay_, (1.0 + updates_) / (10.0 + updates_)));
    std::vector<double> out = {loss.item<double>(), l_diff.item<double>()};
    if (constrained_) {
      out.push_back(vio);
      out.push_back(weight);
    }
    return out;
  }

  /// Validation: diffusion loss (unweighted, in the prediction's terms) of the EMA model on
  /// held-out rows, fixed noise.
  double validate() {
    if (vx_.size(0) == 0) return 0.0;
    torch::NoGradGuard ng;
    ema_->eval();
    at::Generator gv = make_generator(derive_seed(req_.seed, 0xFA11ull));
    const Inputs in = arch_.retrieval ? val_in_ : inputs(vx_, vy_, {});
    const Noised q = noise(in.x0, gv);
    torch::Tensor keep_all = torch::zeros({vx_.size(0)}, torch::kBool).to(device_);
    const torch::Tensor out = ema_->forward(arch_.retrieval ? torch::cat({q.xt, in.xnn}, 1) : q.xt,
                                            q.t - 1, in.cond, keep_all);
    return diffusion_loss(out, in.x0, q, false).item<double>();
  }

  /// The x0-reconstruction error of the EMA model on the held-out rows at precision_levels()
  /// (and, retrieval, that of the paired x_nn itself: the lookup's).
  std::vector<double> validate_parts() {
    if (vx_.size(0) == 0) return {};
    ema_->eval();
    const Inputs in = arch_.retrieval ? val_in_ : inputs(vx_, vy_, {});
    std::vector<double> out =
        x0_errors(*ema_, arch_, ab_, vx_, in, precision_levels(), derive_seed(req_.seed, 0xE0ull));
    if (arch_.retrieval) out.push_back(std::sqrt((in.xnn - vx_).pow(2).mean().item<double>()));
    return out;
  }

  const OptionSet& o_;
  const bool constrained_;
  const std::string gen_;
  const Task& task_;
  const TrainRequest& req_;
  TrainingData data_;
  Arch arch_;
  double p_uncond_ = 0, ema_decay_ = 0, lr_ = 0, lambda_ = 0, grad_cap_ = 0, vio_rows_ = 1;
  double min_snr_gamma_ = 5;
  int epochs_ = 0, batch_ = 0, retrieval_pool_ = 200;
  std::string vio_schedule_, init_, hyper_, loss_weight_;
  // retrieval: the bank (the training rows, unit box), the rows' pairs, the residual scale and
  // the held-out rows' fixed inputs.
  torch::Tensor bank_x_, bank_y_, scale_;
  Neighbours train_nb_;
  Inputs val_in_;
  torch::Device device_;
  std::shared_ptr<TorchTask> tt_;                  // violation_source companion
  std::shared_ptr<Task> vio_task_;                 // violation_source task
  std::unique_ptr<TaskViolation> task_violation_;  // ... its V
  std::string vio_source_;
  Denoiser net_{nullptr}, ema_{nullptr};
  std::unique_ptr<torch::optim::Adam> opt_;
  torch::Tensor ab_, vx_, vy_;
  long long updates_ = 0, nonfinite_rows_ = 0, skipped_updates_ = 0;
};

}  // namespace

void DiffusionGenerator::train(const Task& task, const TrainRequest& req,
                               const TrainProgressFn& progress) {
  if (req.out.empty()) throw InvalidInput("dsrun train needs --out MODEL");
  if (options_.get_string("denoiser") == "unet") {  // before the data is read
    if (task.spec().sequence_steps <= 0)
      throw InvalidInput("--generator-opt denoiser=unet: task '" + task.name() +
                         "' declares no sequence layout (TaskSpec::sequence_steps); use "
                         "denoiser=mlp");
    parse_mults(options_.get_string("unet_mults"), "--generator-opt unet_mults");
  }
  DiffusionTrainer(options_, constrained_, task, req).run(progress);
}

DenoiserPrecision denoiser_precision(const Task& task, const std::string& model_path,
                                     const std::string& data_path, long long max_rows) {
  const ModelFile m = read_model_file(model_path, {}, task.name());
  const std::string gen = m.attr("generator");
  if (gen != "dm" && gen != "cdm")
    throw InvalidInput("model " + model_path + ": a " + gen + " model, expected dm or cdm");
  Arch arch;
  arch.set_task(task);
  read_arch(m, model_path, arch);
  nlohmann::json hyper;
  try {
    hyper = nlohmann::json::parse(m.attr("hyperparameters"));
  } catch (const nlohmann::json::exception& e) {
    throw InvalidInput("model " + model_path + ": hyperparameters are not JSON: " + e.what());
  }
  TrainingData data = load_training_data(data_path, task, hyper.value("validation", 0.1),
                                         hyper.value("seed", std::uint64_t{1}),
                                         hyper.value("x_range", std::string("data")));
  data.renormalise(Normaliser::from_model(m, model_path));
  DenoiserPrecision p;
  p.model = model_path;
  p.prediction = arch.prediction;
  p.retrieval = arch.retrieval;
  p.same_dataset = hyper.value("dataset_sha256", std::string()) == data.sha256;
  p.levels = precision_levels();
  torch::Tensor vx = data.val_x, vy = data.val_y;
  if (max_rows > 0 && vx.size(0) > max_rows) {
    vx = vx.narrow(0, 0, max_rows);
    vy = vy.narrow(0, 0, max_rows);
  }
  p.rows = vx.size(0);
  if (p.rows == 0) throw InvalidInput("model " + model_path + ": no held-out rows in " + data_path);
  Denoiser net(arch);
  load_module(*net, m, "net.", model_path);
  net->eval();
  const int pool = hyper.value("retrieval_pool", 200);
  const Neighbours nb = pair_neighbours(vx, vy, data.train_x, data.train_y, pool);
  at::Generator g = make_generator(derive_seed(hyper.value("seed", std::uint64_t{1}), 0x7a1ull));
  const torch::Tensor rows = pick_neighbour(nb, torch::arange(vx.size(0), torch::kLong), g);
  const torch::Tensor xnn = data.train_x.index_select(0, rows);
  Inputs in{vx, vy, {}};
  if (arch.retrieval) {
    const torch::Tensor ynn = data.train_y.index_select(0, rows);
    in = {(vx - xnn) / net->res_scale.unsqueeze(0), torch::cat({vy, vy - ynn}, 1), xnn};
  }
  const Schedule sched(arch.diffusion_steps);
  p.x0_rmse = x0_errors(*net, arch, sched.alpha_bar, vx, in, p.levels,
                        derive_seed(hyper.value("seed", std::uint64_t{1}), 0xE0ull));
  p.lookup_rmse = std::sqrt((xnn - vx).pow(2).mean().item<double>());
  return p;
}

}  // namespace ds::learn
