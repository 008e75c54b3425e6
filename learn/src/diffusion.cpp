// dm / cdm: conditional diffusion over normalised x, LibTorch (see diffusion_generator.hpp).
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>

#include "diffusolve/dataset.hpp"
#include "diffusolve/learn/diffusion_generator.hpp"
#include "diffusolve/learn/torch_loader.hpp"
#include "diffusolve/learn/torch_util.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/model_file.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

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
       "ddpm: all K diffusion steps; ddim: `steps` strided deterministic steps",
       {"ddpm", "ddim"}},
      {"steps", OptionType::kInt, "50", "DDIM steps", {}, 1, 100000},
      hint_option("near_optimal"),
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
    specs.push_back({"violation_task_options", OptionType::kString, "{}",
                     "training: JSON object of task options for the LibTorch companion that "
                     "computes V, applied after the dataset's (e.g. {\"fixed_steps\":20} for a "
                     "cheaper cr3bp rollout)"});
  }
  options_ = OptionSet(std::move(specs));
}

DiffusionGenerator::~DiffusionGenerator() = default;

std::string DiffusionGenerator::provenance() const {
  if (impl_->model_path.empty()) return {};
  return "model " + impl_->model_path + " sha256 " + impl_->model_sha;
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
}

Mat DiffusionGenerator::generate(const Task& task, const Vec& y, int count, std::uint64_t seed) {
  Impl& s = *impl_;
  if (!s.net) throw InvalidInput("generator '" + name() + "': prepare() was not called");
  if (count < 0) throw InvalidInput("generator '" + name() + "': count must be >= 0");
  if (count == 0) return Mat(0, task.num_variables());
  torch::NoGradGuard no_grad;
  const torch::Device device = pick_device(options_.get_string("device"));
  s.net->to(device);
  at::Generator g = make_generator(seed);
  const auto f32 = torch::TensorOptions().dtype(torch::kFloat32);
  const int n = s.arch.n, K = s.arch.diffusion_steps;
  const double c = options_.get_double("guidance");
  torch::Tensor yn = s.norm.condition(y).unsqueeze(0).expand({count, std::max(s.arch.k, 1)});
  torch::Tensor y2 = torch::cat({yn, yn}, 0).to(device);
  torch::Tensor drop =
      torch::cat({torch::zeros({count}, torch::kBool), torch::ones({count}, torch::kBool)})
          .to(device);
  torch::Tensor x = torch::randn({count, n}, g, f32).to(device);
  const auto ab = s.sched->alpha_bar, al = s.sched->alpha, be = s.sched->beta;
  const auto eps_at = [&](const torch::Tensor& xt, int t) {
    if (c == 1.0) {  // the conditional noise alone: half the work
      torch::Tensor tt =
          torch::full({count}, t - 1, torch::TensorOptions().dtype(torch::kLong)).to(device);
      return s.net->forward(xt, tt, y2.narrow(0, 0, count), drop.narrow(0, 0, count));
    }
    torch::Tensor tt =
        torch::full({2 * count}, t - 1, torch::TensorOptions().dtype(torch::kLong)).to(device);
    torch::Tensor e = s.net->forward(torch::cat({xt, xt}, 0), tt, y2, drop);
    auto parts = e.chunk(2, 0);
    return c * parts[0] + (1.0 - c) * parts[1];
  };
  if (options_.get_string("sampler") == "ddpm") {
    for (int t = K; t >= 1; --t) {
      const double abt = ab[t - 1].item<double>(), at = al[t - 1].item<double>();
      const double abp = t > 1 ? ab[t - 2].item<double>() : 1.0, bt = be[t - 1].item<double>();
      torch::Tensor e = eps_at(x, t);
      torch::Tensor x0 = ((x - std::sqrt(1 - abt) * e) / std::sqrt(abt)).clamp(-1, 1);
      // Posterior q(x_{t-1} | x_t, x0): mean and variance beta_tilde.
      torch::Tensor mean =
          (std::sqrt(abp) * bt / (1 - abt)) * x0 + (std::sqrt(at) * (1 - abp) / (1 - abt)) * x;
      if (t > 1) {
        const double var = bt * (1 - abp) / (1 - abt);
        x = mean + std::sqrt(var) * torch::randn({count, n}, g, f32).to(device);
      } else {
        x = mean;
      }
    }
  } else {
    const int S = std::min<int>(static_cast<int>(options_.get_int("steps")), K);
    std::vector<int> ts;
    for (int i = 0; i < S; ++i)
      ts.push_back(K - static_cast<int>(std::llround(static_cast<double>(i) * K / S)));
    for (std::size_t i = 0; i < ts.size(); ++i) {
      const int t = ts[i];
      const int tp = i + 1 < ts.size() ? ts[i + 1] : 0;
      const double abt = ab[t - 1].item<double>(), abp = tp > 0 ? ab[tp - 1].item<double>() : 1.0;
      torch::Tensor e = eps_at(x, t);
      torch::Tensor x0 = ((x - std::sqrt(1 - abt) * e) / std::sqrt(abt)).clamp(-1, 1);
      e = (x - std::sqrt(abt) * x0) / std::sqrt(1 - abt);
      x = std::sqrt(abp) * x0 + std::sqrt(1 - abp) * e;
    }
  }
  return s.norm.to_box(x.clamp(-1, 1).to(torch::kCPU), task);
}

void DiffusionGenerator::train(const Task& task, const TrainRequest& req,
                               const TrainProgressFn& progress) {
  const std::string gen = name();
  if (req.out.empty()) throw InvalidInput("dsrun train needs --out MODEL");
  TrainingData data = load_training_data(req.data, task, req.validation, req.seed);
  Arch arch;
  arch.n = task.num_variables();
  arch.k = task.num_conditions();
  arch.hidden = static_cast<int>(options_.get_int("hidden"));
  arch.blocks = static_cast<int>(options_.get_int("blocks"));
  arch.diffusion_steps = static_cast<int>(options_.get_int("diffusion_steps"));
  const double p_uncond = options_.get_double("p_uncond");
  const double ema_decay = options_.get_double("ema");
  const int epochs = req.epochs > 0 ? req.epochs : 200;
  const int batch = req.batch > 0 ? req.batch : (constrained_ ? 1024 : 256);
  const double lr = req.lr > 0 ? req.lr : 1e-3;
  const double lambda = constrained_ ? (req.lambda >= 0 ? req.lambda : 1.0) : 0.0;
  const double grad_cap = constrained_ ? options_.get_double("violation_grad_cap") : 0.0;
  const std::string vio_schedule =
      constrained_ ? options_.get_string("violation_schedule") : std::string();
  set_threads(req.threads);
  const torch::Device device = pick_device(req.device);

  std::shared_ptr<TorchTask> tt;
  if (constrained_) {
    if (req.task_plugin.empty())
      throw InvalidInput(
          "generator 'cdm' needs the task plugin's path (for its LibTorch companion)");
    tt = load_torch_task(req.task_plugin);
    apply_json_options(tt->task(), data.info.task_options, "dataset " + req.data + " task_options");
    apply_json_options(tt->task(), options_.get_string("violation_task_options"),
                       "--generator-opt violation_task_options");
  }

  torch::manual_seed(static_cast<std::uint64_t>(req.seed));
  Denoiser net(arch);
  Denoiser ema(arch);
  net->to(device);
  ema->to(device);
  const std::string init = options_.get_string("init");
  if (!init.empty()) {
    // Both the trained and the averaged weights start from the given model's (EMA) weights.
    const ModelFile m = read_model_file(init, {}, task.name());
    const std::string g = m.attr("generator");
    if (g != "dm" && g != "cdm")
      throw InvalidInput("--generator-opt init=" + init + ": a " + g +
                         " model, expected a dm or cdm model");
    const std::pair<const char*, int> dims[] = {{"hidden", arch.hidden},
                                                {"blocks", arch.blocks},
                                                {"embed", arch.embed},
                                                {"diffusion_steps", arch.diffusion_steps}};
    for (const auto& [a, value] : dims)
      if (m.attr(a) != std::to_string(value))
        throw InvalidInput("--generator-opt init=" + init + ": " + a + " = " + m.attr(a) +
                           ", this training uses " + std::to_string(value));
    load_module(*net, m, "net.", init);
  }
  copy_parameters(*net, *ema);
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(lr));
  Schedule sched(arch.diffusion_steps);
  const torch::Tensor ab = sched.alpha_bar.to(device);

  nlohmann::json hyper = {{"epochs", epochs},
                          {"batch", batch},
                          {"lr", lr},
                          {"lambda", lambda},
                          {"hidden", arch.hidden},
                          {"blocks", arch.blocks},
                          {"embed", arch.embed},
                          {"diffusion_steps", arch.diffusion_steps},
                          {"p_uncond", p_uncond},
                          {"ema", ema_decay},
                          {"seed", req.seed},
                          {"validation", req.validation},
                          {"dataset_sha256", data.sha256}};
  if (constrained_) {
    hyper["violation_task_options"] = options_.get_string("violation_task_options");
    hyper["violation_grad_cap"] = grad_cap;
    hyper["violation_schedule"] = vio_schedule;
  }
  if (!init.empty()) hyper["init_sha256"] = sha256_file(init);
  const std::string hyper_text = json_text(hyper);
  const auto make_file = [&](bool checkpoint, int epoch) {
    ModelFile m;
    m.attrs = model_attrs(gen, task, req, data, hyper_text, epoch);
    m.attrs["hidden"] = std::to_string(arch.hidden);
    m.attrs["blocks"] = std::to_string(arch.blocks);
    m.attrs["embed"] = std::to_string(arch.embed);
    m.attrs["diffusion_steps"] = std::to_string(arch.diffusion_steps);
    data.norm.store(m);
    save_module(*ema, m, "net.");  // the EMA weights are the model
    if (checkpoint) {
      save_module(*net, m, "train.");
      save_adam(opt, *net, m, "adam.");
    }
    return m;
  };

  const torch::Tensor vx = data.val_x.to(device), vy = data.val_y.to(device);
  data.train_x = data.train_x.to(device);
  data.train_y = data.train_y.to(device);
  long long updates = 0, nonfinite_rows = 0, skipped_updates = 0;
  TrainHooks hooks;
  hooks.parts = constrained_
                    ? std::vector<std::string>{"diffusion_loss", "violation_loss", "weight"}
                    : std::vector<std::string>{"diffusion_loss"};
  // Forward process q(x_t | x_0): a step t in 1..K per row, the noise, alpha_bar_t and x_t.
  struct Noised {
    torch::Tensor t, eps, abt, xt;
  };
  const auto noise = [&](const torch::Tensor& x0, at::Generator& g) {
    Noised q;
    q.t = torch::randint(1, arch.diffusion_steps + 1, {x0.size(0)}, g,
                         torch::TensorOptions().dtype(torch::kLong))
              .to(device);
    q.eps = torch::randn(x0.sizes(), g, torch::TensorOptions()).to(device);
    q.abt = ab.index_select(0, q.t - 1).unsqueeze(1);
    q.xt = q.abt.sqrt() * x0 + (1 - q.abt).sqrt() * q.eps;
    return q;
  };
  hooks.step = [&](const torch::Tensor& x0, const torch::Tensor& y, at::Generator& g) {
    net->train();
    const auto B = x0.size(0);
    const auto [t, eps, abt, xt] = noise(x0, g);
    torch::Tensor drop = (torch::rand({B}, g) < p_uncond).to(device);
    torch::Tensor pred = net->forward(xt, t - 1, y, drop);
    torch::Tensor l_diff = torch::mse_loss(pred, eps);
    torch::Tensor loss = l_diff;
    torch::Tensor l_vio;
    double vio = 0;
    if (constrained_ && lambda > 0) {
      // The condition is never dropped in L_vio: only rows that kept it.
      torch::Tensor keep = torch::logical_not(drop).nonzero().squeeze(1);
      if (keep.numel() > 0) {
        torch::Tensor x0_hat =
            ((xt - (1 - abt).sqrt() * pred) / abt.sqrt()).index_select(0, keep).clamp(-1, 1);
        // V in double: a rollout (cr3bp) of a poor x0_hat loses too much in float32.
        torch::Tensor xb = data.norm.x_from_unit(x0_hat.to(torch::kCPU)).to(torch::kFloat64);
        torch::Tensor yb =
            data.norm.y_from_unit(y.index_select(0, keep).to(torch::kCPU)).to(torch::kFloat64);
        // The weight of V at each row's noise level (violation_schedule).
        const torch::Tensor tk = t.index_select(0, keep).to(torch::kCPU).to(torch::kFloat64);
        torch::Tensor w;
        if (vio_schedule == "alpha_bar")
          w = abt.index_select(0, keep).squeeze(1).to(torch::kCPU).to(torch::kFloat64);
        else if (vio_schedule == "low_noise")
          w = (tk <= arch.diffusion_steps / 10.0).to(torch::kFloat64);
        else
          w = 1.0 / tk;
        torch::Tensor v = tt->violation(xb, yb);
        // A row whose V is not finite (a rollout through a primary) would poison every gradient
        // (0 * inf in its backward): such rows are left out of the graph altogether.
        torch::Tensor finite = torch::isfinite(v.detach());
        if (!finite.all().item<bool>()) {
          torch::Tensor ok = finite.nonzero().squeeze(1);
          nonfinite_rows += v.size(0) - ok.size(0);
          v = ok.numel() > 0 ? tt->violation(xb.index_select(0, ok), yb.index_select(0, ok))
                             : torch::zeros({0}, xb.options());
          w = w.index_select(0, ok);
        }
        if (v.numel() > 0) {
          l_vio = (w * v).sum() / static_cast<double>(keep.numel());
          loss = loss + lambda * l_vio.to(torch::kFloat32).to(device);
          vio = l_vio.item<double>();
        }
      }
    }
    opt.zero_grad();
    double weight = lambda;
    if (l_vio.defined() && grad_cap > 0) {
      // Two gradients: a rollout's V (cr3bp) can have a gradient orders of magnitude above the
      // diffusion loss's and would wipe out what the denoiser learns; its weight is capped.
      const std::vector<torch::Tensor> params = net->parameters();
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
      if (nv > 0 && lambda * nv > grad_cap * nd) weight = grad_cap * nd / nv;
      for (std::size_t i = 0; i < params.size(); ++i) {
        torch::Tensor gsum = gd[i].defined() ? gd[i].clone() : torch::zeros_like(params[i]);
        if (gv[i].defined()) gsum += weight * gv[i];
        params[i].mutable_grad() = gsum;
      }
    } else {
      loss.backward();
    }
    if (constrained_) {
      // Last line of defence: a non-finite gradient (e.g. a derivative of sqrt at 0 inside a
      // rollout) skips this update instead of turning every weight into NaN.
      bool finite_grad = true;
      for (const auto& p : net->parameters())
        if (p.grad().defined() && !torch::isfinite(p.grad()).all().item<bool>()) {
          finite_grad = false;
          break;
        }
      if (!finite_grad) {
        ++skipped_updates;
        return std::vector<double>{l_diff.item<double>(), l_diff.item<double>(), vio, 0.0};
      }
    }
    opt.step();
    // EMA with the usual warm-up: the average forgets its random start within ~10 steps.
    ++updates;
    ema_update(*net, *ema, std::min(ema_decay, (1.0 + updates) / (10.0 + updates)));
    std::vector<double> out = {loss.item<double>(), l_diff.item<double>()};
    if (constrained_) {
      out.push_back(vio);
      out.push_back(weight);
    }
    return out;
  };
  // Validation: diffusion loss of the EMA model on held-out rows, fixed noise.
  hooks.validate = [&]() -> double {
    if (vx.size(0) == 0) return 0.0;
    torch::NoGradGuard ng;
    ema->eval();
    at::Generator gv = make_generator(derive_seed(req.seed, 0xFA11ull));
    const auto [t, eps, abt, xt] = noise(vx, gv);
    torch::Tensor keep_all = torch::zeros({vx.size(0)}, torch::kBool).to(device);
    return torch::mse_loss(ema->forward(xt, t - 1, vy, keep_all), eps).item<double>();
  };
  hooks.make_file = make_file;
  hooks.restore = [&](const ModelFile& c, const std::string& path) {
    const long long per_epoch = (data.train_x.size(0) + batch - 1) / batch;
    updates = std::stoll(c.attr("epochs_done")) * per_epoch;
    load_module(*ema, c, "net.", path);
    load_module(*net, c, "train.", path);
    load_adam(opt, *net, c, "adam.", path);
  };
  run_training(req, data, gen, task.name(), hyper_text, epochs, batch, hooks, progress);
  if (nonfinite_rows > 0 || skipped_updates > 0)
    std::fprintf(stderr,
                 "cdm: %lld rows with a non-finite V were left out of L_vio; %lld updates with a "
                 "non-finite gradient were skipped\n",
                 nonfinite_rows, skipped_updates);
}

}  // namespace ds::learn
