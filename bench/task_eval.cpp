// ds_task_eval — benchmark of a task plugin's evaluations: constraints, exact Jacobian, objective
// gradient and exact Lagrangian Hessian, in microseconds per call (best of 5 blocks). Successive
// calls alternate between two points 1e-12 apart, so a task's cache of its last evaluation
// (cr3bp keeps one) never serves a timed call. Then the sparse path (what Ipopt calls): the first
// sparsity probe, constraint_jacobian_values and lagrangian_hessian_values, each also as a
// multiple of one constraints evaluation. The dense calls are skipped above --dense-up-to
// variables (default 2000: an n x n Hessian at n = 5,000 is 200 MB and minutes of Jet passes).
//
//   build/bench/ds_task_eval two_car [--reps 400] [--dense-up-to 2000] [--option NAME=VALUE]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/loader.hpp"

namespace {
double time_us(const std::function<void()>& f, int reps) {
  f();
  double best = 1e300;
  for (int block = 0; block < 5; ++block) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < reps; ++i) f();
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    best = std::min(best, us / reps);
  }
  return best;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: ds_task_eval TASK [--reps N] [--dense-up-to N] [--option NAME=VALUE]\n");
    return 2;
  }
  int reps = 400, dense_up_to = 2000;
  std::vector<std::pair<std::string, std::string>> options;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc || (a != "--reps" && a != "--dense-up-to" && a != "--option")) {
      std::fprintf(stderr, "ds_task_eval: unknown or incomplete argument '%s'\n", a.c_str());
      return 2;
    }
    const std::string v = argv[++i];
    if (a == "--reps") reps = std::max(1, std::atoi(v.c_str()));
    if (a == "--dense-up-to") dense_up_to = std::atoi(v.c_str());
    if (a == "--option") {
      const auto eq = v.find('=');
      if (eq == std::string::npos) {
        std::fprintf(stderr, "ds_task_eval: --option expects NAME=VALUE, got '%s'\n", v.c_str());
        return 2;
      }
      options.emplace_back(v.substr(0, eq), v.substr(eq + 1));
    }
  }
  try {
    auto task = ds::load_task(argv[1]);
    for (const auto& [name, value] : options) task->set_option(name, value);
    const bool dense = task->num_variables() <= dense_up_to;
    ds::Rng rng(1);
    const ds::Vec y = task->test_conditions(1).front();
    ds::Vec x(task->num_variables());
    for (int i = 0; i < x.size(); ++i)
      x[i] = rng.uniform(task->lower_bounds()[i], task->upper_bounds()[i]);
    ds::Vec x2 = x;
    x2[0] = x[0] != 0.0 ? x[0] * (1.0 + 1e-12) : 1e-300;
    int flip = 0;
    const auto point = [&]() -> const ds::Vec& { return (++flip & 1) ? x2 : x; };
    ds::Vec g, h, grad;
    ds::RowMat jac;
    ds::Mat hess;
    std::printf("task %s: n = %d, inequalities = %d, equalities = %d\n", task->name().c_str(),
                task->num_variables(), task->num_inequalities(), task->num_equalities());
    // The first sparsity probe, before any other call (AutoDiffTask caches it per option setting).
    const auto t_probe = std::chrono::steady_clock::now();
    const std::size_t jnz = task->jacobian_sparsity().size();
    const double probe_j_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_probe).count();
    double probe_h_s = 0.0;
    std::size_t hnz = 0;
    if (task->has_lagrangian_hessian()) {
      const auto t_h = std::chrono::steady_clock::now();
      hnz = task->hessian_sparsity().size();
      probe_h_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_h).count();
    }
    const double c_us = time_us([&] { task->constraints(point(), y, g, h); }, reps * 10);
    std::printf("  constraints          %10.2f us\n", c_us);
    if (dense)
      std::printf("  constraint_jacobian  %10.2f us\n",
                  time_us([&] { task->constraint_jacobian(point(), y, g, h, jac); }, reps));
    else
      std::printf("  constraint_jacobian  (dense, skipped: n > %d)\n", dense_up_to);
    std::printf("  objective_gradient   %10.2f us\n",
                time_us([&] { task->objective_gradient(point(), y, grad); }, reps));
    std::printf("  jacobian non-zeros   %10zu of %lld\n", jnz,
                static_cast<long long>(task->num_constraints()) * task->num_variables());
    const ds::Vec lg = ds::Vec::Constant(task->num_inequalities(), 0.5);
    const ds::Vec lh = ds::Vec::Constant(task->num_equalities(), 0.5);
    if (task->has_lagrangian_hessian()) {
      if (dense)
        std::printf("  lagrangian_hessian   %10.2f us\n",
                    time_us([&] { task->lagrangian_hessian(point(), y, 1.0, lg, lh, hess); },
                            std::max(1, reps / 100)));
      else
        std::printf("  lagrangian_hessian   (dense, skipped: n > %d)\n", dense_up_to);
      std::printf("  hessian non-zeros    %10zu of %lld (lower triangle)\n", hnz,
                  static_cast<long long>(task->num_variables()) * (task->num_variables() + 1) / 2);
    }
    // The sparse path (appended rows; the ones above keep their meaning).
    ds::Vec v;
    std::printf("  first probe          %10.3f s jacobian_sparsity, %.3f s hessian_sparsity\n",
                probe_j_s, probe_h_s);
    const double jv_us =
        time_us([&] { task->constraint_jacobian_values(point(), y, g, h, v); }, reps);
    std::printf("  jacobian_values      %10.2f us (%.1fx constraints)\n", jv_us, jv_us / c_us);
    if (task->has_lagrangian_hessian()) {
      const double hv_us =
          time_us([&] { task->lagrangian_hessian_values(point(), y, 1.0, lg, lh, v); },
                  std::max(1, reps / 10));
      std::printf("  hessian_values       %10.2f us (%.1fx constraints)\n", hv_us, hv_us / c_us);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds_task_eval: %s\n", e.what());
    return 1;
  }
  return 0;
}
