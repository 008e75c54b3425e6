// cvae-lstm: CVAE (Gaussian-mixture prior) for the non-control variables + LSTM for the controls.
#include <torch/torch.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "diffusolve/learn/cvae_lstm_generator.hpp"
#include "diffusolve/learn/torch_util.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

namespace ds::learn {
namespace {

struct Layout {
  int n = 0, k = 0, nc = 0, steps = 0, width = 0;
  int latent = 8, components = 10, hidden = 128, layers = 2;
  /// Column c of the model's (canonical) order -- the non-control variables, then step 0's
  /// controls, step 1's, ... -- is column to_task[c] of x; to_model is the inverse.
  torch::Tensor to_task, to_model;
};

Layout layout_of(const Task& task) {
  const TaskSpec& s = task.spec();
  if (s.sequence_steps <= 0 || s.sequence_width <= 0)
    throw InvalidInput("generator 'cvae-lstm': task '" + s.name +
                       "' does not declare a control-sequence layout (TaskSpec::sequence_offset, "
                       "sequence_steps, sequence_width covering all n variables)");
  check_sequence_layout(s);
  Layout l;
  l.n = s.num_variables;
  l.k = std::max(s.num_conditions, 1);
  l.nc = s.sequence_offset;
  l.steps = s.sequence_steps;
  l.width = s.sequence_width;
  std::vector<std::int64_t> to_task(static_cast<std::size_t>(l.n)), to_model(to_task.size());
  for (int i = 0; i < l.nc; ++i) to_task[static_cast<std::size_t>(i)] = i;
  for (int st = 0; st < l.steps; ++st)
    for (int j = 0; j < l.width; ++j)
      to_task[static_cast<std::size_t>(l.nc + st * l.width + j)] = sequence_index(s, st, j);
  for (std::size_t c = 0; c < to_task.size(); ++c)
    to_model[static_cast<std::size_t>(to_task[c])] = static_cast<std::int64_t>(c);
  l.to_task = torch::tensor(to_task, torch::kLong);
  l.to_model = torch::tensor(to_model, torch::kLong);
  return l;
}

/// A task-independent description of the layout, stored with the model and checked on load.
nlohmann::json layout_json(const TaskSpec& s) {
  const int step_stride = sequence_index(s, 1, 0) - sequence_index(s, 0, 0);
  const int control_stride = s.sequence_width > 1 ? sequence_index(s, 0, 1) - s.sequence_offset : 1;
  return {{"offset", s.sequence_offset},
          {"steps", s.sequence_steps},
          {"width", s.sequence_width},
          {"step_stride", step_stride},
          {"control_stride", control_stride}};
}

torch::nn::Sequential mlp(int in, int hidden, int out) {
  return torch::nn::Sequential(torch::nn::Linear(in, hidden), torch::nn::SiLU(),
                               torch::nn::Linear(hidden, hidden), torch::nn::SiLU(),
                               torch::nn::Linear(hidden, out));
}

struct NetImpl : torch::nn::Module {
  explicit NetImpl(const Layout& l) : lay(l) {
    const int nc = std::max(l.nc, 1);
    enc = register_module("enc", mlp(nc + l.k, l.hidden, 2 * l.latent));
    dec = register_module("dec", mlp(l.latent + l.k, l.hidden, nc));
    prior_mu = register_parameter("prior_mu", torch::randn({l.components, l.latent}));
    prior_logvar = register_parameter("prior_logvar", torch::zeros({l.components, l.latent}));
    prior_logit = register_parameter("prior_logit", torch::zeros({l.components}));
    init = register_module("init", torch::nn::Linear(nc + l.k, 2 * l.layers * l.hidden));
    lstm =
        register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(l.width + nc + l.k, l.hidden)
                                                    .num_layers(l.layers)
                                                    .batch_first(true)));
    head = register_module("head", torch::nn::Linear(l.hidden, l.width));
  }
  // log N(z; mu, exp(logvar)) summed over the last dim.
  static torch::Tensor log_normal(const torch::Tensor& z, const torch::Tensor& mu,
                                  const torch::Tensor& logvar) {
    return (-0.5 * (std::log(2 * M_PI) + logvar + (z - mu).pow(2) / logvar.exp())).sum(-1);
  }
  torch::Tensor log_prior(const torch::Tensor& z) {  // (B)
    auto lp = log_normal(z.unsqueeze(1), prior_mu.unsqueeze(0), prior_logvar.unsqueeze(0));
    return torch::logsumexp(lp + torch::log_softmax(prior_logit, 0).unsqueeze(0), 1);
  }
  std::tuple<torch::Tensor, torch::Tensor> initial_state(const torch::Tensor& c) {
    auto hc = torch::tanh(init(c)).view({c.size(0), 2, lay.layers, lay.hidden});
    return {hc.select(1, 0).transpose(0, 1).contiguous(),
            hc.select(1, 1).transpose(0, 1).contiguous()};
  }
  Layout lay;
  torch::nn::Sequential enc{nullptr}, dec{nullptr};
  torch::Tensor prior_mu, prior_logvar, prior_logit;
  torch::nn::Linear init{nullptr};
  torch::nn::LSTM lstm{nullptr};
  torch::nn::Linear head{nullptr};
};
TORCH_MODULE(Net);

// Splits unit-box rows (task order) into the non-control part (B, max(nc, 1)) and the controls
// (B, S, W) in step order.
std::pair<torch::Tensor, torch::Tensor> split(const torch::Tensor& x_task, const Layout& l) {
  const torch::Tensor x = x_task.index_select(1, l.to_task);
  torch::Tensor nc = l.nc > 0 ? x.slice(1, 0, l.nc) : torch::zeros({x.size(0), 1}, x.options());
  return {nc, x.slice(1, l.nc, l.n).reshape({x.size(0), l.steps, l.width})};
}

}  // namespace

struct CvaeLstmGenerator::Impl {
  Layout lay;
  Net net{nullptr};
  Normaliser norm;
  std::string path, sha;
};

CvaeLstmGenerator::CvaeLstmGenerator() : impl_(std::make_unique<Impl>()) {
  options_ = OptionSet({
      {"model", OptionType::kString, "",
       "model file (HDF5, from dsrun train); empty: the shipped default <task>/cvae-lstm.h5"},
      {"threads", OptionType::kInt, "0", "LibTorch threads (0: every core)", {}, 0, 1024},
      hint_option("near_optimal"),
      {"beta", OptionType::kDouble, "0.01", "training: weight of the KL term", {}, 0.0, 100.0},
      {"hidden", OptionType::kInt, "128", "training: width of the MLPs and the LSTM", {}, 8, 4096},
      x_range_option(),
  });
}

CvaeLstmGenerator::~CvaeLstmGenerator() = default;

StartHint CvaeLstmGenerator::hint() const {
  return hint_from(options_);
}

std::string CvaeLstmGenerator::provenance() const {
  return impl_->path.empty() ? std::string() : "model " + impl_->path + " sha256 " + impl_->sha;
}

void CvaeLstmGenerator::prepare(const Task& task) {
  Impl& s = *impl_;
  const ModelFile m = load_model_for(options_, name(), task, &s.path);
  s.lay = layout_of(task);
  s.lay.hidden = std::stoi(m.attr("hidden"));
  s.lay.latent = std::stoi(m.attr("latent"));
  s.lay.components = std::stoi(m.attr("components"));
  // The layout the model was trained on must be the task's: a model of the controls in the
  // wrong order still loads and samples, but learns (and proposes) the wrong sequence. Models
  // written before the layout was recorded used the interleaved layout.
  const TaskSpec& spec = task.spec();
  const nlohmann::json want = layout_json(spec);
  const auto it = m.attrs.find("sequence_layout");
  const bool interleaved = sequence_index(spec, 0, 1) == spec.sequence_offset + 1 &&
                           sequence_index(spec, 1, 0) == spec.sequence_offset + spec.sequence_width;
  if (it == m.attrs.end() ? !interleaved : nlohmann::json::parse(it->second) != want)
    throw InvalidInput(
        "generator 'cvae-lstm': model " + s.path + " was trained on the layout " +
        (it == m.attrs.end() ? std::string("interleaved (no sequence_layout)") : it->second) +
        ", but task '" + spec.name + "' declares " + want.dump() +
        ": retrain it (dsrun train --generator cvae-lstm)");
  set_threads(static_cast<int>(options_.get_int("threads")));
  s.net = Net(s.lay);
  load_module(*s.net, m, "net.", s.path);
  s.norm = Normaliser::from_model(m, s.path);
  s.net->eval();
  s.sha = sha256_file(s.path);
}

Mat CvaeLstmGenerator::generate(const Task& task, const Vec& y, int count, std::uint64_t seed) {
  Impl& s = *impl_;
  if (!s.net) throw InvalidInput("generator 'cvae-lstm': prepare() was not called");
  if (count < 0) throw InvalidInput("generator 'cvae-lstm': count must be >= 0");
  if (count == 0) return Mat(0, task.num_variables());
  torch::NoGradGuard ng;
  const Layout& l = s.lay;
  at::Generator g = make_generator(seed);
  torch::Tensor yb = s.norm.condition(y).unsqueeze(0).expand({count, l.k});
  // z from the mixture prior.
  torch::Tensor comp = torch::multinomial(torch::softmax(s.net->prior_logit, 0), count, true, g);
  torch::Tensor mu = s.net->prior_mu.index_select(0, comp);
  torch::Tensor sd = (0.5 * s.net->prior_logvar.index_select(0, comp)).exp();
  torch::Tensor z = mu + sd * torch::randn(mu.sizes(), g, mu.options());
  torch::Tensor nc = torch::tanh(s.net->dec->forward(torch::cat({z, yb}, 1)));
  torch::Tensor c = torch::cat({nc, yb}, 1);
  auto state = s.net->initial_state(c);
  torch::Tensor prev = torch::zeros({count, 1, l.width});
  std::vector<torch::Tensor> controls;
  for (int t = 0; t < l.steps; ++t) {
    torch::Tensor in = torch::cat({prev, c.unsqueeze(1)}, 2);
    auto out = s.net->lstm->forward(in, state);
    state = std::get<1>(out);
    prev = torch::tanh(s.net->head(std::get<0>(out)));
    controls.push_back(prev);
  }
  torch::Tensor seq = torch::cat(controls, 1).reshape({count, l.steps * l.width});
  torch::Tensor x = l.nc > 0 ? torch::cat({nc, seq}, 1) : seq;
  return s.norm.to_box(x.index_select(1, l.to_model), task);
}

namespace {

// Losses of one batch: reconstruction of the non-control part, KL (Monte Carlo against the
// mixture prior), and the teacher-forced control sequence. g: the noise of z (nullptr: z = mean).
std::array<torch::Tensor, 3> cvae_losses(Net& net, const Layout& l, const torch::Tensor& x,
                                         const torch::Tensor& y, at::Generator* g) {
  auto [nc, seq] = split(x, l);
  auto ml = net->enc->forward(torch::cat({nc, y}, 1)).chunk(2, 1);
  torch::Tensor noise =
      g ? torch::randn(ml[0].sizes(), *g, ml[0].options()) : torch::zeros_like(ml[0]);
  torch::Tensor z = ml[0] + (0.5 * ml[1]).exp() * noise;
  torch::Tensor rec = torch::mse_loss(torch::tanh(net->dec->forward(torch::cat({z, y}, 1))), nc);
  torch::Tensor kl = (NetImpl::log_normal(z, ml[0], ml[1]) - net->log_prior(z)).mean();
  torch::Tensor c = torch::cat({nc, y}, 1);
  torch::Tensor prev =
      torch::cat({torch::zeros({x.size(0), 1, l.width}), seq.slice(1, 0, l.steps - 1)}, 1);
  torch::Tensor in = torch::cat({prev, c.unsqueeze(1).expand({x.size(0), l.steps, c.size(1)})}, 2);
  auto out = net->lstm->forward(in, net->initial_state(c));
  torch::Tensor seq_loss = torch::mse_loss(torch::tanh(net->head(std::get<0>(out))), seq);
  return std::array<torch::Tensor, 3>{rec, kl, seq_loss};
}

}  // namespace

void CvaeLstmGenerator::train(const Task& task, const TrainRequest& req,
                              const TrainProgressFn& progress) {
  if (req.out.empty()) throw InvalidInput("dsrun train needs --out MODEL");
  Layout l = layout_of(task);
  l.hidden = static_cast<int>(options_.get_int("hidden"));
  TrainingData data =
      load_training_data(req.data, task, req.validation, req.seed, options_.get_string("x_range"));
  const int epochs = req.epochs > 0 ? req.epochs : 200;
  const int batch = req.batch > 0 ? req.batch : 256;
  const double lr = req.lr > 0 ? req.lr : 1e-3;
  const double beta = options_.get_double("beta");
  set_threads(req.threads);
  (void)pick_device(req.device);  // CPU path (the LSTM loop is latency bound)
  torch::manual_seed(req.seed);
  Net net(l);
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(lr));
  const nlohmann::json hyper = {{"epochs", epochs},
                                {"batch", batch},
                                {"lr", lr},
                                {"beta", beta},
                                {"hidden", l.hidden},
                                {"latent", l.latent},
                                {"components", l.components},
                                {"seed", req.seed},
                                {"validation", req.validation},
                                {"x_range", options_.get_string("x_range")},
                                {"dataset_sha256", data.sha256}};
  const std::string hyper_text = hyper.dump();

  TrainHooks hooks;
  hooks.parts = {"reconstruction_loss", "kl_loss", "sequence_loss"};
  hooks.step = [&](const torch::Tensor& x, const torch::Tensor& y, at::Generator& g) {
    net->train();
    auto [rec, kl, seq] = cvae_losses(net, l, x, y, &g);
    torch::Tensor loss = rec + beta * kl + seq;
    opt.zero_grad();
    loss.backward();
    opt.step();
    return std::vector<double>{loss.item<double>(), rec.item<double>(), kl.item<double>(),
                               seq.item<double>()};
  };
  hooks.validate = [&]() -> double {
    if (data.val_x.size(0) == 0) return 0.0;
    torch::NoGradGuard ng;
    auto [rec, kl, seq] = cvae_losses(net, l, data.val_x, data.val_y, nullptr);
    return (rec + seq).item<double>();
  };
  hooks.make_file = [&](bool checkpoint, int epoch) {
    ModelFile m;
    m.attrs = model_attrs(name(), task, req, data, hyper_text, epoch);
    m.attrs["hidden"] = std::to_string(l.hidden);
    m.attrs["latent"] = std::to_string(l.latent);
    m.attrs["components"] = std::to_string(l.components);
    m.attrs["sequence_layout"] = layout_json(task.spec()).dump();
    data.norm.store(m);
    save_module(*net, m, "net.");
    if (checkpoint) save_adam(opt, *net, m, "adam.");
    return m;
  };
  hooks.restore = [&](const ModelFile& c, const std::string& path) {
    load_module(*net, c, "net.", path);
    load_adam(opt, *net, c, "adam.", path);
  };
  run_training(req, data, name(), task.name(), hyper_text, epochs, batch, hooks, progress);
}

}  // namespace ds::learn
