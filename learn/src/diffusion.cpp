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
#include "diffusolve/provenance.hpp"
#include "diffusolve/solution_bank.hpp"
#include "diffusolve/verify.hpp"

namespace ds::learn {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Arch {
  int n = 0, k = 0;
  int hidden = 256, blocks = 3, embed = 128;
  int diffusion_steps = 500;
};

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
    in = register_module("in", torch::nn::Linear(a.n, a.hidden));
    t1 = register_module("t1", torch::nn::Linear(a.embed, a.hidden));
    t2 = register_module("t2", torch::nn::Linear(a.hidden, a.hidden));
    y1 = register_module("y1", torch::nn::Linear(std::max(a.k, 1), a.hidden));
    y2 = register_module("y2", torch::nn::Linear(a.hidden, a.hidden));
    null_y = register_parameter("null_y", torch::zeros({a.hidden}));
    for (int b = 0; b < a.blocks; ++b)
      blocks.push_back(register_module("block" + std::to_string(b), Block(a.hidden)));
    out_norm =
        register_module("out_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({a.hidden})));
    out = register_module("out", torch::nn::Linear(a.hidden, a.n));
  }
  /// x (B, n) normalised, t (B) long, y (B, k) normalised, drop (B) bool: use the null condition.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& y,
                        const torch::Tensor& drop) {
    auto te = t2(torch::silu(t1(step_embedding(t, arch.embed))));
    auto ye = y2(torch::silu(y1(y)));
    ye = torch::where(drop.unsqueeze(1), null_y.unsqueeze(0).expand_as(ye), ye);
    auto cond = te + ye;
    auto h = in(x);
    for (auto& b : blocks) h = b->forward(h, cond);
    return out(torch::silu(out_norm(h)));
  }
  Arch arch;
  torch::nn::Linear in{nullptr}, t1{nullptr}, t2{nullptr}, y1{nullptr}, y2{nullptr};
  torch::Tensor null_y;
  std::vector<Block> blocks;
  torch::nn::LayerNorm out_norm{nullptr};
  torch::nn::Linear out{nullptr};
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
// step T, start=nearest). eps_at(x, t): the guided noise estimate at step t; draw(): fresh noise
// of x's shape. DDPM: ancestral sampling through every step, as the paper samples.
template <class Eps, class Draw>
torch::Tensor sample_ddpm(torch::Tensor x, const Schedule& sched, int T, const Eps& eps_at,
                          const Draw& draw) {
  const auto ab = sched.alpha_bar, al = sched.alpha, be = sched.beta;
  for (int t = T; t >= 1; --t) {
    const double abt = ab[t - 1].item<double>(), at = al[t - 1].item<double>();
    const double abp = t > 1 ? ab[t - 2].item<double>() : 1.0, bt = be[t - 1].item<double>();
    torch::Tensor e = eps_at(x, t);
    torch::Tensor x0 = ((x - std::sqrt(1 - abt) * e) / std::sqrt(abt)).clamp(-1, 1);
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
template <class Eps, class Draw>
torch::Tensor sample_ddim(torch::Tensor x, const Schedule& sched, int T, int S, const Eps& eps_at,
                          double eta, const Draw& draw) {
  const auto ab = sched.alpha_bar;
  std::vector<int> ts;
  for (int i = 0; i < S; ++i)
    ts.push_back(T - static_cast<int>(std::llround(static_cast<double>(i) * T / S)));
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const int t = ts[i];
    const int tp = i + 1 < ts.size() ? ts[i + 1] : 0;
    const double abt = ab[t - 1].item<double>(), abp = tp > 0 ? ab[tp - 1].item<double>() : 1.0;
    torch::Tensor e = eps_at(x, t);
    torch::Tensor x0 = ((x - std::sqrt(1 - abt) * e) / std::sqrt(abt)).clamp(-1, 1);
    e = (x - std::sqrt(abt) * x0) / std::sqrt(1 - abt);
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
};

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
       "(with steps >= the model's K it is the ddpm sampler); 0 deterministic DDIM, the only "
       "DDIM before the option (bench/results/eta.md)",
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
      {"guidance",
       OptionType::kDouble,
       "1",
       "classifier-free guidance weight c: c * eps(x, k, y) + (1 - c) * eps(x, k, null) (paper "
       "code: 5; 1, the conditional model alone, halves the raw violation on our models)",
       {},
       0.0,
       100.0},
      {"threads", OptionType::kInt, "0", "LibTorch threads (0: every core)", {}, 0, 1024},
      {"device",
       OptionType::kString,
       "cpu",
       "cpu or cuda (where LibTorch has it)",
       {"cpu", "cuda"}},
      {"hidden", OptionType::kInt, "256", "training: width of the denoiser", {}, 8, 8192},
      {"blocks", OptionType::kInt, "3", "training: residual blocks", {}, 1, 64},
      {"diffusion_steps", OptionType::kInt, "500", "training: K", {}, 2, 100000},
      {"p_uncond", OptionType::kDouble, "0.1", "training: condition dropout", {}, 0.0, 1.0},
      {"ema",
       OptionType::kDouble,
       "0.999",
       "training: EMA decay of the weights",
       {},
       0.0,
       0.999999},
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
  s.arch.n = task.num_variables();
  s.arch.k = task.num_conditions();
  s.arch.hidden = std::stoi(m.attr("hidden"));
  s.arch.blocks = std::stoi(m.attr("blocks"));
  s.arch.embed = std::stoi(m.attr("embed"));
  s.arch.diffusion_steps = std::stoi(m.attr("diffusion_steps"));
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
  if (options_.get_string("start") == "nearest") {
    const SolutionBank bank =
        open_solution_bank(task, options_.get_string("start_data"), name(), "start_data");
    s.nearest = NearestSolutions(bank.data);
    s.start_provenance = "; start nearest, level " + options_.get_string("start_level") +
                         ", dataset " + bank.path + " sha256 " + sha256_file(bank.path);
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
  if (C <= 1) return sample_rows(task, requests);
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
  return out;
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
  torch::Tensor y2 = torch::cat({yn, yn}, 0).to(device);
  torch::Tensor drop =
      torch::cat({torch::zeros({b}, torch::kBool), torch::ones({b}, torch::kBool)}).to(device);
  // The start: pure noise at step K, or (start=nearest) each request's nearest-condition
  // solutions, its asked rows, noised to step T.
  const bool from_nearest = options_.get_string("start") == "nearest";
  const int T =
      from_nearest
          ? std::clamp(static_cast<int>(std::llround(options_.get_double("start_level") * K)), 1, K)
          : K;
  torch::Tensor x = draw();
  if (from_nearest) {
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
    const double abt = s.sched->alpha_bar[T - 1].item<double>();
    x = std::sqrt(abt) * x0 + std::sqrt(1 - abt) * x;
  }
  const auto eps_at = [&](const torch::Tensor& xt, int t) {
    if (c == 1.0) {  // the conditional noise alone: half the work
      torch::Tensor tt =
          torch::full({b}, t - 1, torch::TensorOptions().dtype(torch::kLong)).to(device);
      return s.net->forward(xt, tt, y2.narrow(0, 0, b), drop.narrow(0, 0, b));
    }
    torch::Tensor tt =
        torch::full({2 * b}, t - 1, torch::TensorOptions().dtype(torch::kLong)).to(device);
    torch::Tensor e = s.net->forward(torch::cat({xt, xt}, 0), tt, y2, drop);
    auto parts = e.chunk(2, 0);
    return c * parts[0] + (1.0 - c) * parts[1];
  };
  if (options_.get_string("sampler") == "ddpm") {
    x = sample_ddpm(x, *s.sched, T, eps_at, draw);
  } else {
    const int steps = std::min<int>(static_cast<int>(options_.get_int("steps")), K);
    const int S =
        std::clamp(static_cast<int>(std::llround(static_cast<double>(steps) * T / K)), 1, T);
    x = sample_ddim(x, *s.sched, T, S, eps_at, options_.get_double("eta"), draw);
  }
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
    arch_.n = task.num_variables();
    arch_.k = task.num_conditions();
    arch_.hidden = static_cast<int>(o.get_int("hidden"));
    arch_.blocks = static_cast<int>(o.get_int("blocks"));
    arch_.diffusion_steps = static_cast<int>(o.get_int("diffusion_steps"));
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
    copy_parameters(*net_, *ema_);
    opt_ = std::make_unique<torch::optim::Adam>(net_->parameters(), torch::optim::AdamOptions(lr_));
    ab_ = Schedule(arch_.diffusion_steps).alpha_bar.to(device_);
    hyper_ = hyper_text();
    vx_ = data_.val_x.to(device_);
    vy_ = data_.val_y.to(device_);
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

  /// Both the trained and the averaged weights start from the given model's (EMA) weights.
  void load_init() {
    const ModelFile m = read_model_file(init_, {}, task_.name());
    const std::string g = m.attr("generator");
    if (g != "dm" && g != "cdm")
      throw InvalidInput("--generator-opt init=" + init_ + ": a " + g +
                         " model, expected a dm or cdm model");
    const std::pair<const char*, int> dims[] = {{"hidden", arch_.hidden},
                                                {"blocks", arch_.blocks},
                                                {"embed", arch_.embed},
                                                {"diffusion_steps", arch_.diffusion_steps}};
    for (const auto& [a, value] : dims)
      if (m.attr(a) != std::to_string(value))
        throw InvalidInput("--generator-opt init=" + init_ + ": " + a + " = " + m.attr(a) +
                           ", this training uses " + std::to_string(value));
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
    return json_text(hyper);
  }

  ModelFile make_file(bool checkpoint, int epoch) {
    ModelFile m;
    m.attrs = model_attrs(gen_, task_, req_, data_, hyper_, epoch);
    m.attrs["hidden"] = std::to_string(arch_.hidden);
    m.attrs["blocks"] = std::to_string(arch_.blocks);
    m.attrs["embed"] = std::to_string(arch_.embed);
    m.attrs["diffusion_steps"] = std::to_string(arch_.diffusion_steps);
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
  torch::Tensor violation_loss(const Noised& q, const torch::Tensor& pred, const torch::Tensor& y,
                               const torch::Tensor& drop, at::Generator& g, double& vio) {
    const torch::Tensor kept = torch::logical_not(drop).nonzero().squeeze(1);
    if (kept.numel() == 0) return {};
    torch::Tensor keep = kept;
    torch::Tensor w = violation_weights(q, keep);
    if (vio_rows_ < 1) subsample_rows(keep, w, g);
    if (keep.numel() == 0) return {};
    torch::Tensor x0_hat =
        ((q.xt - (1 - q.abt).sqrt() * pred) / q.abt.sqrt()).index_select(0, keep).clamp(-1, 1);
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
  std::vector<double> step(const torch::Tensor& x0, const torch::Tensor& y, at::Generator& g) {
    net_->train();
    const auto B = x0.size(0);
    const Noised q = noise(x0, g);
    torch::Tensor drop = (torch::rand({B}, g) < p_uncond_).to(device_);
    torch::Tensor pred = net_->forward(q.xt, q.t - 1, y, drop);
    torch::Tensor l_diff = torch::mse_loss(pred, q.eps);
    torch::Tensor loss = l_diff;
    torch::Tensor l_vio;
    double vio = 0;
    if (constrained_ && lambda_ > 0) {
      // The condition is never dropped in L_vio: only rows that kept it.
      l_vio = violation_loss(q, pred, y, drop, g, vio);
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

  /// Validation: diffusion loss of the EMA model on held-out rows, fixed noise.
  double validate() {
    if (vx_.size(0) == 0) return 0.0;
    torch::NoGradGuard ng;
    ema_->eval();
    at::Generator gv = make_generator(derive_seed(req_.seed, 0xFA11ull));
    const Noised q = noise(vx_, gv);
    torch::Tensor keep_all = torch::zeros({vx_.size(0)}, torch::kBool).to(device_);
    return torch::mse_loss(ema_->forward(q.xt, q.t - 1, vy_, keep_all), q.eps).item<double>();
  }

  const OptionSet& o_;
  const bool constrained_;
  const std::string gen_;
  const Task& task_;
  const TrainRequest& req_;
  TrainingData data_;
  Arch arch_;
  double p_uncond_ = 0, ema_decay_ = 0, lr_ = 0, lambda_ = 0, grad_cap_ = 0, vio_rows_ = 1;
  int epochs_ = 0, batch_ = 0;
  std::string vio_schedule_, init_, hyper_;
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
  DiffusionTrainer(options_, constrained_, task, req).run(progress);
}

}  // namespace ds::learn
