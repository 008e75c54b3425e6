#include "diffusolve/learn/torch_util.hpp"

#include <ATen/CPUGeneratorImpl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "diffusolve/files.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/pipeline.hpp"
#include "diffusolve/provenance.hpp"

namespace ds::learn {
namespace {

torch::Tensor to_tensor(const Vec& v) {
  std::vector<float> f(v.data(), v.data() + v.size());
  if (f.empty()) f.push_back(0.0f);
  return torch::tensor(f);
}

ModelArray to_array(const std::string& name, const torch::Tensor& t) {
  ModelArray a;
  a.name = name;
  torch::Tensor c = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
  for (auto s : c.sizes()) a.shape.push_back(s);
  a.data.assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  return a;
}

void from_array(const ModelArray& a, torch::Tensor& t, const std::string& path) {
  std::vector<std::int64_t> want(t.sizes().begin(), t.sizes().end());
  if (want != a.shape)
    throw InvalidInput("model file " + path + ": array " + a.name +
                       " has another shape than this model expects (corrupt, or another "
                       "architecture?)");
  torch::NoGradGuard ng;
  torch::Tensor src = torch::from_blob(const_cast<float*>(a.data.data()), t.sizes(),
                                       torch::TensorOptions().dtype(torch::kFloat32));
  t.copy_(src.to(t.dtype()));
}

const ModelArray& need(const ModelFile& f, const std::string& name, const std::string& path) {
  const ModelArray* a = f.find(name);
  if (a == nullptr) throw InvalidInput("model file " + path + ": missing array " + name);
  return *a;
}

}  // namespace

void set_threads(int n) {
  torch::set_num_threads(n > 0 ? n : std::max(1, available_cores()));
}

torch::Device pick_device(const std::string& name) {
  if (name == "cpu" || name.empty()) return torch::kCPU;
  if (name == "cuda") {
    if (!torch::cuda::is_available())
      throw InvalidInput("device 'cuda': this LibTorch has no CUDA device available (use cpu)");
    return torch::kCUDA;
  }
  throw InvalidInput("device '" + name + "': expected cpu or cuda");
}

at::Generator make_generator(std::uint64_t seed) {
  return at::detail::createCPUGenerator(seed);
}

Normaliser Normaliser::from_task(const Task& task) {
  const TaskSpec& s = task.spec();
  return {to_tensor(s.lower), to_tensor(s.upper), to_tensor(s.condition_lower),
          to_tensor(s.condition_upper)};
}

Normaliser Normaliser::from_data(const Task& task, const torch::Tensor& x, double pad) {
  Normaliser n = from_task(task);
  const torch::Tensor xd = x.to(torch::kFloat64);
  const torch::Tensor lo = std::get<0>(xd.min(0)), hi = std::get<0>(xd.max(0));
  const torch::Tensor blo = n.x_lo.to(torch::kFloat64), bhi = n.x_hi.to(torch::kFloat64);
  const torch::Tensor brange = bhi - blo;
  // Width: the data's range widened by pad on each side, at least 1e-3 of the bounds' range,
  // at most all of it; the box slides to stay inside the bounds.
  const torch::Tensor w =
      torch::minimum(torch::maximum((hi - lo) * (1 + 2 * pad), brange * 1e-3), brange);
  // (A fixed variable, lower = upper, gets w = 0 and so keeps the task's box.)
  const torch::Tensor a = torch::minimum(torch::maximum((lo + hi - w) * 0.5, blo), bhi - w);
  n.x_lo = a.to(torch::kFloat32);
  n.x_hi = (a + w).to(torch::kFloat32);
  return n;
}

Normaliser Normaliser::from_model(const ModelFile& m, const std::string& path) {
  Normaliser n;
  const auto get = [&](const char* name) {
    const ModelArray& a = need(m, name, path);
    return torch::tensor(a.data);
  };
  n.x_lo = get("norm.x_lo");
  n.x_hi = get("norm.x_hi");
  n.y_lo = get("norm.y_lo");
  n.y_hi = get("norm.y_hi");
  return n;
}

void Normaliser::store(ModelFile& m) const {
  m.arrays.push_back(to_array("norm.x_lo", x_lo));
  m.arrays.push_back(to_array("norm.x_hi", x_hi));
  m.arrays.push_back(to_array("norm.y_lo", y_lo));
  m.arrays.push_back(to_array("norm.y_hi", y_hi));
}

namespace {
torch::Tensor unit(const torch::Tensor& v, const torch::Tensor& lo, const torch::Tensor& hi) {
  torch::Tensor r = (hi - lo).to(v.dtype());
  torch::Tensor safe = torch::where(r > 0, r, torch::ones_like(r));
  return torch::where(r > 0, 2 * (v - lo.to(v.dtype())) / safe - 1, torch::zeros_like(v));
}
torch::Tensor box(const torch::Tensor& u, const torch::Tensor& lo, const torch::Tensor& hi) {
  return lo.to(u.dtype()) + (u + 1) * 0.5 * (hi - lo).to(u.dtype());
}
}  // namespace

torch::Tensor Normaliser::x_to_unit(const torch::Tensor& x) const {
  return unit(x, x_lo, x_hi);
}
torch::Tensor Normaliser::x_from_unit(const torch::Tensor& u) const {
  return box(u, x_lo, x_hi);
}
torch::Tensor Normaliser::y_to_unit(const torch::Tensor& y) const {
  return unit(y, y_lo, y_hi);
}
torch::Tensor Normaliser::y_from_unit(const torch::Tensor& u) const {
  return box(u, y_lo, y_hi);
}

torch::Tensor Normaliser::condition(const Vec& y) const {
  return y.size() == 0 ? torch::zeros({1}) : y_to_unit(to_tensor(y));
}

Mat Normaliser::to_box(const torch::Tensor& u, const Task& task) const {
  torch::Tensor x = x_from_unit(u.to(torch::kFloat64)).contiguous();
  const auto rows = x.size(0), cols = x.size(1);
  Mat m(rows, cols);
  const double* p = x.data_ptr<double>();
  const Vec& lo = task.lower_bounds();
  const Vec& hi = task.upper_bounds();
  for (std::int64_t r = 0; r < rows; ++r)
    for (std::int64_t c = 0; c < cols; ++c) m(r, c) = std::clamp(p[r * cols + c], lo[c], hi[c]);
  return m;
}

OptionSpec x_range_option() {
  return {"x_range",
          OptionType::kString,
          "data",
          "training: the box x is scaled to [-1, 1] over: data (where the training optima lie, "
          "plus 5% each side, within the bounds) or bounds (the task's variable bounds)",
          {"data", "bounds"}};
}

void TrainingData::renormalise(const Normaliser& to) {
  const auto move = [&](const torch::Tensor& u) {
    return to.x_to_unit(norm.x_from_unit(u.to(torch::kFloat64))).clamp(-1, 1).to(torch::kFloat32);
  };
  train_x = move(train_x);
  val_x = move(val_x);
  norm.x_lo = to.x_lo;
  norm.x_hi = to.x_hi;
}

TrainingData load_training_data(const std::string& path, const Task& task, double validation,
                                std::uint64_t seed, const std::string& x_range) {
  if (path.empty()) throw InvalidInput("--data: a dataset file is required");
  if (x_range != "data" && x_range != "bounds")
    throw InvalidInput("x_range '" + x_range + "': expected data or bounds");
  if (!(validation >= 0 && validation < 1))
    throw InvalidInput("--validation: expected a fraction in [0, 1)");
  const Dataset d = read_dataset(path, task.name());
  check_dataset_dims(d.info, task.name(), task.num_variables(), task.num_conditions(),
                     "--data " + path);
  TrainingData t;
  t.info = d.info;
  t.sha256 = sha256_file(path);
  const int n = task.num_variables(), k = std::max(task.num_conditions(), 1);
  std::vector<float> xs, ys;
  std::int64_t rows = 0;
  for (const auto& a : d.attempts) {
    if (!a.verified || !a.x.allFinite()) continue;
    xs.insert(xs.end(), a.x.data(), a.x.data() + n);
    const Vec& y = d.conditions[static_cast<std::size_t>(a.condition)];
    if (y.size() == 0)
      ys.push_back(0.0f);
    else
      ys.insert(ys.end(), y.data(), y.data() + y.size());
    ++rows;
  }
  if (rows < 2)
    throw InvalidInput("--data " + path + ": " + std::to_string(rows) +
                       " verified solutions; training needs at least 2");
  torch::Tensor x = torch::from_blob(xs.data(), {rows, n}).clone();
  t.norm = x_range == "data" ? Normaliser::from_data(task, x) : Normaliser::from_task(task);
  x = t.norm.x_to_unit(x).clamp(-1, 1);
  torch::Tensor y = torch::from_blob(ys.data(), {rows, k}).clone();
  if (task.num_conditions() > 0) y = t.norm.y_to_unit(y);
  at::Generator g = make_generator(derive_seed(seed, 0x5911ull));
  torch::Tensor perm = torch::randperm(rows, g, torch::TensorOptions().dtype(torch::kLong));
  const std::int64_t nval =
      rows >= 10 ? static_cast<std::int64_t>(std::llround(validation * rows)) : 0;
  t.val_x = x.index_select(0, perm.slice(0, 0, nval));
  t.val_y = y.index_select(0, perm.slice(0, 0, nval));
  t.train_x = x.index_select(0, perm.slice(0, nval, rows));
  t.train_y = y.index_select(0, perm.slice(0, nval, rows));
  return t;
}

void apply_json_options(Configurable& c, const std::string& json_text, const std::string& what) {
  const nlohmann::json j = nlohmann::json::parse(json_text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    throw InvalidInput(what + ": not a JSON object of options");
  for (const auto& [k, v] : j.items()) {
    try {
      c.set_option(k, v.is_string() ? v.get<std::string>() : v.dump());
    } catch (const InvalidInput& e) {
      throw InvalidInput(what + ": option " + k + ": " + e.what());
    }
  }
}

void save_module(torch::nn::Module& m, ModelFile& f, const std::string& prefix) {
  for (const auto& p : m.named_parameters())
    f.arrays.push_back(to_array(prefix + p.key(), p.value()));
  for (const auto& b : m.named_buffers()) f.arrays.push_back(to_array(prefix + b.key(), b.value()));
}

void load_module(torch::nn::Module& m, const ModelFile& f, const std::string& prefix,
                 const std::string& path) {
  for (auto& p : m.named_parameters()) from_array(need(f, prefix + p.key(), path), p.value(), path);
  for (auto& b : m.named_buffers()) from_array(need(f, prefix + b.key(), path), b.value(), path);
}

void save_adam(torch::optim::Adam& opt, torch::nn::Module& m, ModelFile& f,
               const std::string& prefix) {
  for (const auto& p : m.named_parameters()) {
    auto it = opt.state().find(c10::guts::to_string(p.value().unsafeGetTensorImpl()));
    if (it == opt.state().end()) continue;
    auto& st = static_cast<torch::optim::AdamParamState&>(*it->second);
    f.arrays.push_back(to_array(prefix + p.key() + ".exp_avg", st.exp_avg()));
    f.arrays.push_back(to_array(prefix + p.key() + ".exp_avg_sq", st.exp_avg_sq()));
    f.arrays.push_back(
        to_array(prefix + p.key() + ".step", torch::full({1}, static_cast<double>(st.step()))));
  }
}

void load_adam(torch::optim::Adam& opt, torch::nn::Module& m, const ModelFile& f,
               const std::string& prefix, const std::string& path) {
  for (auto& p : m.named_parameters()) {
    const ModelArray* step = f.find(prefix + p.key() + ".step");
    if (step == nullptr) continue;
    auto st = std::make_unique<torch::optim::AdamParamState>();
    torch::Tensor a = torch::zeros_like(p.value()), b = torch::zeros_like(p.value());
    from_array(need(f, prefix + p.key() + ".exp_avg", path), a, path);
    from_array(need(f, prefix + p.key() + ".exp_avg_sq", path), b, path);
    st->exp_avg(a);
    st->exp_avg_sq(b);
    st->step(static_cast<std::int64_t>(step->data.at(0)));
    opt.state()[c10::guts::to_string(p.value().unsafeGetTensorImpl())] = std::move(st);
  }
}

void copy_parameters(torch::nn::Module& src, torch::nn::Module& dst) {
  torch::NoGradGuard ng;
  auto s = src.parameters(), d = dst.parameters();
  for (std::size_t i = 0; i < s.size(); ++i) d[i].copy_(s[i]);
}

void ema_update(torch::nn::Module& net, torch::nn::Module& ema, double decay) {
  torch::NoGradGuard ng;
  auto s = net.parameters(), d = ema.parameters();
  for (std::size_t i = 0; i < s.size(); ++i) d[i].mul_(decay).add_(s[i], 1.0 - decay);
}

}  // namespace ds::learn

namespace ds::learn {

void run_training(const TrainRequest& req, const TrainingData& data, const std::string& generator,
                  const std::string& task, const std::string& hyper, int epochs, int batch,
                  TrainHooks& hooks, const TrainProgressFn& progress) {
  const std::string ckpt = req.out + ".ckpt";
  int start = 0;
  if (req.resume && ::access(ckpt.c_str(), R_OK) == 0) {
    const ModelFile c = read_model_file(ckpt, generator, task);
    if (c.attr("hyperparameters") == hyper) {
      hooks.restore(c, ckpt);
      start = std::stoi(c.attr("epochs_done"));
    }
  }
  const std::string csv_path = req.out + ".loss.csv";
  std::string csv;
  double before_s = 0.0;  // the curve's time at the checkpoint: a resume counts on from it
  if (start > 0) {
    std::ifstream in(csv_path);
    std::string line, last;
    for (int l = 0; l <= start && std::getline(in, line); ++l) {
      csv += line + "\n";
      if (l > 0) last = line;
    }
    const std::size_t comma = last.rfind(',');
    if (comma != std::string::npos) {
      char* end = nullptr;
      const double v = std::strtod(last.c_str() + comma + 1, &end);
      if (end != last.c_str() + comma + 1 && std::isfinite(v) && v >= 0.0) before_s = v;
    }
  } else {
    csv = "epoch,train_loss";
    for (const auto& p : hooks.parts) csv.append(",").append(p);
    csv += ",validation_loss";
    for (const auto& p : hooks.validation_parts) csv.append(",").append(p);
    csv += ",elapsed_s\n";
  }
  const auto t0 = std::chrono::steady_clock::now();
  const std::int64_t n = data.train_x.size(0);
  const torch::Device device = data.train_x.device();
  for (int epoch = start; epoch < epochs; ++epoch) {
    at::Generator g = make_generator(derive_seed(req.seed, static_cast<std::uint64_t>(epoch)));
    torch::Tensor perm = torch::randperm(n, g, torch::TensorOptions().dtype(torch::kLong));
    std::vector<double> sums(hooks.parts.size() + 1, 0.0);
    int steps = 0;
    for (std::int64_t b0 = 0; b0 < n; b0 += batch) {
      torch::Tensor idx = perm.slice(0, b0, std::min<std::int64_t>(b0 + batch, n)).to(device);
      const std::vector<double> l =
          hooks.step(data.train_x.index_select(0, idx), data.train_y.index_select(0, idx), g);
      for (std::size_t i = 0; i < sums.size() && i < l.size(); ++i) sums[i] += l[i];
      ++steps;
    }
    TrainProgress p;
    p.epoch = epoch + 1;
    p.epochs = epochs;
    p.train_loss = sums[0] / std::max(steps, 1);
    for (std::size_t i = 0; i < hooks.parts.size(); ++i)
      p.parts.emplace_back(hooks.parts[i], sums[i + 1] / std::max(steps, 1));
    p.validation_loss = hooks.validate ? hooks.validate() : 0.0;
    p.first_epoch = start;
    p.run_elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    p.elapsed_s = before_s + p.run_elapsed_s;
    csv.append(std::to_string(p.epoch)).append(",").append(std::to_string(p.train_loss));
    for (const auto& part : p.parts) csv.append(",").append(std::to_string(part.second));
    csv.append(",").append(std::to_string(p.validation_loss));
    if (hooks.validate_parts) {
      const std::vector<double> extra = hooks.validate_parts();
      for (std::size_t i = 0; i < hooks.validation_parts.size(); ++i)
        csv.append(",").append(i < extra.size() ? std::to_string(extra[i]) : "nan");
    }
    csv.append(",").append(std::to_string(p.elapsed_s)).append("\n");
    // The curve first: a kill before the checkpoint leaves one extra line, dropped on resume.
    write_text_atomic(csv_path, csv);
    write_model_file(ckpt, hooks.make_file(true, epoch + 1));
    if (progress) progress(p);
  }
  write_model_file(req.out, hooks.make_file(false, epochs));
  ::unlink(ckpt.c_str());
}

}  // namespace ds::learn

namespace ds::learn {

OptionSpec hint_option(const std::string& def) {
  return {"hint",
          OptionType::kString,
          def,
          "start hint handed to the solver (near_optimal: its warm profile under profile=auto)",
          {"unknown", "near_optimal"}};
}

StartHint hint_from(const OptionSet& options) {
  return options.get_string("hint") == "near_optimal" ? StartHint::kNearOptimal
                                                      : StartHint::kUnknown;
}

ModelFile load_model_for(const OptionSet& options, const std::string& generator, const Task& task,
                         std::string* path_out) {
  std::string path = options.get_string("model");
  if (path.empty()) {
    const std::string rel = task.name() + "/" + generator + ".h5";
    path = find_data_file(rel);
    if (path.empty())
      throw InvalidInput(
          "generator '" + generator + "': no default model " + rel + " for task '" + task.name() +
          "' on the data search path; train one with: dsrun train --task " + task.name() +
          " --generator " + generator + " --data data/" + task.name() + "/train.h5 --out data/" +
          rel + " (see data/README.md), or pass --model FILE");
  }
  ModelFile m = read_model_file(path, generator, task.name());
  const int n = std::stoi(m.attr("num_variables")), k = std::stoi(m.attr("num_conditions"));
  if (n != task.num_variables() || k != task.num_conditions())
    throw InvalidInput("model file " + path + ": trained for n = " + std::to_string(n) +
                       ", k = " + std::to_string(k) + ", task '" + task.name() +
                       "' has n = " + std::to_string(task.num_variables()) +
                       ", k = " + std::to_string(task.num_conditions()));
  if (path_out != nullptr) *path_out = path;
  return m;
}

std::map<std::string, std::string> model_attrs(const std::string& generator, const Task& task,
                                               const TrainRequest& req, const TrainingData& data,
                                               const std::string& hyper, int epochs_done) {
  return {{"generator", generator},
          {"task", task.name()},
          {"num_variables", std::to_string(task.num_variables())},
          {"num_conditions", std::to_string(task.num_conditions())},
          {"hyperparameters", hyper},
          {"dataset", req.data},
          {"dataset_sha256", data.sha256},
          {"dataset_rows", std::to_string(data.rows())},
          {"task_options", data.info.task_options},
          {"git_revision", git_revision()},
          {"created_utc", utc_timestamp()},
          {"command", req.command},
          {"epochs_done", std::to_string(epochs_done)}};
}

}  // namespace ds::learn
