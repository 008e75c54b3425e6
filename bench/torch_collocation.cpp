// ds_torch_collocation — what the LibTorch companion costs on the collocation example (issue 18):
// one batch of the cdm violation loss V = sum |h| (forward + backward), through the generic
// column-per-variable instantiation (x unbound into n column tensors, the task's templates run on
// them) and through the example's tensor_constraints (one strided view per state component),
// at each size; and the largest difference between the two paths' h.
//
//   build/bench/ds_torch_collocation [--sizes 99,999] [--batch 32]
//
// Compiled from the example's own source as its companion is (DS_TORCH_COMPANION, see
// bench/CMakeLists.txt), so both paths are the example's code.
#include "../examples/cartpole_collocation/cartpole_collocation.cpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <sstream>

namespace {

double time_ms(const std::function<void()>& f, int reps) {
  f();
  double best = 1e300;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(
        best,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> sizes = {99, 999};
  int batch = 32;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--batch") {
      batch = std::max(1, std::atoi(argv[i + 1]));
    } else if (a == "--sizes") {
      sizes.clear();
      std::stringstream ss(argv[i + 1]);
      std::string item;
      while (std::getline(ss, item, ',')) sizes.push_back(std::stoi(item));
    } else {
      std::fprintf(stderr, "usage: ds_torch_collocation [--sizes A,B] [--batch B]\n");
      return 2;
    }
  }
  torch::set_num_threads(1);
  std::printf("LibTorch companion of cartpole_collocation, batch %d, float64, 1 thread\n", batch);
  std::printf("%-10s %8s %26s %26s %16s\n", "intervals", "n", "columns fwd+bwd [ms]",
              "tensor_constraints [ms]", "max |dh|");
  for (const int size : sizes) {
    CartPole task;
    task.set_option("intervals", std::to_string(size));
    const int n = task.num_variables(), me = task.num_equalities();
    ds::Rng rng(3);
    const auto f64 = torch::TensorOptions().dtype(torch::kFloat64);
    torch::Tensor x = torch::empty({batch, n}, f64), y = torch::empty({batch, 3}, f64);
    auto xa = x.accessor<double, 2>();
    auto ya = y.accessor<double, 2>();
    for (int b = 0; b < batch; ++b) {
      for (int i = 0; i < n; ++i)
        xa[b][i] = rng.uniform(task.lower_bounds()[i], task.upper_bounds()[i]);
      const ds::Vec yc = task.sample_condition(rng);
      for (int i = 0; i < 3; ++i) ya[b][i] = yc[i];
    }
    torch::Tensor h_columns, h_tensor;
    const auto columns = [&] {
      torch::Tensor xg = x.detach().requires_grad_(true);
      std::vector<at::Tensor> xs = xg.unbind(1), ys = y.unbind(1), hs(me), gs;
      task.constraints<at::Tensor, at::Tensor>(xs.data(), ys.data(), gs.data(), hs.data());
      h_columns = torch::stack(hs, 1);
      h_columns.abs().sum().backward();
    };
    const auto tensors = [&] {
      torch::Tensor xg = x.detach().requires_grad_(true), g;
      task.tensor_constraints(xg, y, g, h_tensor);
      h_tensor.abs().sum().backward();
    };
    const double tc = time_ms(columns, size > 500 ? 1 : 3);
    const double tt = time_ms(tensors, 5);
    const double diff = (h_columns - h_tensor).abs().max().item<double>();
    std::printf("%-10d %8d %26.1f %26.2f %16.2e\n", size, n, tc, tt, diff);
  }
  return 0;
}
