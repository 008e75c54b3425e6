// ds_sparse_scaling — what the sparse derivative path costs as a task grows (issue 18). For each
// size, side by side: constraints, constraint_jacobian_values (and its ratio to one constraints
// evaluation), lagrangian_hessian_values (ratio), objective_gradient, the first sparsity probe
// (jacobian_sparsity, then hessian_sparsity, on a freshly loaded plugin), the non-zeros, and a
// worker solving the task with Ipopt (exact Hessian) from a straight-line guess: its status,
// iterations, wall time and peak resident memory (getrusage of a fresh process, one BLAS thread
// as in dsrun's workers).
//
//   build/bench/ds_sparse_scaling build/examples/libcartpole_collocation.so
//       --option intervals --sizes 99,999,9999 [--reps 50] [--no-solve] [--dense-up-to 1000]
//   (one command line)
//
// The size option is a task option (the example's `intervals`); the guess is task-agnostic: the
// midpoint of the box, except for tasks that name their layout (cartpole_collocation: the
// straight line between the boundary states, u = 0). Timings are the best of 5 blocks; calls
// alternate between two points 1e-12 apart so that no cache of the last point serves them.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "diffusolve/loader.hpp"
#include "diffusolve/solver.hpp"

namespace {

using clock_type = std::chrono::steady_clock;

double seconds_since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

double time_us(const std::function<void()>& f, int reps) {
  f();
  double best = 1e300;
  for (int block = 0; block < 5; ++block) {
    const auto t0 = clock_type::now();
    for (int i = 0; i < reps; ++i) f();
    best = std::min(best, 1e6 * seconds_since(t0) / reps);
  }
  return best;
}

// The guess of the worker's solve: the straight line between the boundary states for the
// collocation example, the box midpoint otherwise.
ds::Vec guess(const ds::Task& task, const ds::Vec& y, int intervals) {
  ds::Vec x = 0.5 * (task.lower_bounds() + task.upper_bounds());
  if (task.name() == "cartpole_collocation" && intervals > 0) {
    const double pi = 3.14159265358979323846;
    for (int k = 0; k <= intervals; ++k) {
      const double s = static_cast<double>(k) / intervals;
      x[5 * k + 0] = s * y[0];
      x[5 * k + 1] = s * pi;
      x[5 * k + 2] = y[0] / y[1];
      x[5 * k + 3] = pi / y[1];
      x[5 * k + 4] = 0.0;
    }
  }
  return x;
}

// Worker mode: load, solve once, print "status iterations seconds objective".
int worker(const std::string& plugin, const std::string& option, const std::string& size,
           const std::string& hessian) {
  auto task = ds::load_task(plugin);
  task->set_option(option, size);
  auto ipopt = ds::load_solver("ipopt");
  ipopt->set_option("hessian_approximation", hessian);
  const ds::Vec y = task->test_conditions(1).front();
  const ds::Vec x0 = guess(*task, y, std::stoi(size));
  const ds::SolveResult r = ipopt->solve(*task, y, x0, ds::SolveContext{});
  std::printf("%s %d %.3f %.6g %.2g\n", std::string(ds::to_string(r.status)).c_str(), r.iterations,
              r.wall_time_s, r.objective, r.max_violation);
  return 0;
}

struct WorkerResult {
  std::string line = "(not run)";
  double peak_mb = 0.0;
};

WorkerResult run_worker(const char* self, const std::string& plugin, const std::string& option,
                        const std::string& size, const std::string& hessian) {
  WorkerResult out;
  int fd[2];
  if (pipe(fd) != 0) return out;
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fd[1], 1);
    close(fd[0]);
    close(fd[1]);
    // One BLAS thread, as in dsrun's workers (apps/dsrun sets the same default).
    ::setenv("OPENBLAS_NUM_THREADS", "1", 0);
    execl(self, self, "--worker", plugin.c_str(), option.c_str(), size.c_str(), hessian.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fd[1]);
  std::string text;
  char buf[256];
  ssize_t got;
  while ((got = read(fd[0], buf, sizeof buf)) > 0) text.append(buf, static_cast<size_t>(got));
  close(fd[0]);
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  while (!text.empty() && text.back() == '\n') text.pop_back();
  out.line = WIFEXITED(status) && WEXITSTATUS(status) == 0 ? text : "(worker failed: " + text + ")";
  out.peak_mb = ru.ru_maxrss / 1024.0;  // ru_maxrss is in KiB on Linux
  return out;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc >= 6 && std::string(argv[1]) == "--worker")
      return worker(argv[2], argv[3], argv[4], argv[5]);
    if (argc < 2) {
      std::fprintf(stderr,
                   "usage: ds_sparse_scaling PLUGIN [--option NAME] [--sizes A,B,C] [--reps N] "
                   "[--no-solve] [--dense-up-to N]\n");
      return 2;
    }
    const std::string plugin = argv[1];
    std::string option = "intervals";
    std::vector<std::string> sizes = {"99", "999", "9999"};
    int reps = 50;
    int dense_up_to = 1000;
    bool solve = true;
    for (int i = 2; i < argc; ++i) {
      const std::string a = argv[i];
      const bool has_value = i + 1 < argc;
      if (a == "--option" && has_value)
        option = argv[++i];
      else if (a == "--sizes" && has_value)
        sizes = split(argv[++i]);
      else if (a == "--reps" && has_value)
        reps = std::max(1, std::atoi(argv[++i]));
      else if (a == "--dense-up-to" && has_value)
        dense_up_to = std::atoi(argv[++i]);
      else if (a == "--no-solve")
        solve = false;
      else
        throw ds::InvalidInput("unknown or incomplete argument '" + a + "'");
    }
    struct Column {
      std::string size;
      int n = 0, m = 0;
      std::size_t jnz = 0, hnz = 0;
      double probe_j = 0, probe_h = 0, c = 0, jv = 0, hv = 0, grad = 0, dense_j = -1;
      WorkerResult exact, lbfgs;
    };
    std::vector<Column> cols;
    for (const std::string& size : sizes) {
      Column col;
      col.size = size;
      auto task = ds::load_task(plugin);
      task->set_option(option, size);
      col.n = task->num_variables();
      col.m = task->num_constraints();
      auto t0 = clock_type::now();
      col.jnz = task->jacobian_sparsity().size();
      col.probe_j = seconds_since(t0);
      t0 = clock_type::now();
      col.hnz = task->hessian_sparsity().size();
      col.probe_h = seconds_since(t0);
      ds::Rng rng(1);
      const ds::Vec y = task->test_conditions(1).front();
      ds::Vec x(col.n);
      for (int i = 0; i < col.n; ++i)
        x[i] = rng.uniform(task->lower_bounds()[i], task->upper_bounds()[i]);
      ds::Vec x2 = x;
      x2[0] = x[0] != 0.0 ? x[0] * (1.0 + 1e-12) : 1e-300;
      int flip = 0;
      const auto point = [&]() -> const ds::Vec& { return (++flip & 1) ? x2 : x; };
      ds::Vec g, h, v, grad;
      const ds::Vec lg = ds::Vec::Constant(task->num_inequalities(), 0.5);
      const ds::Vec lh = ds::Vec::Constant(task->num_equalities(), 0.5);
      col.c = time_us([&] { task->constraints(point(), y, g, h); }, reps * 10);
      col.jv = time_us([&] { task->constraint_jacobian_values(point(), y, g, h, v); }, reps);
      col.hv = time_us([&] { task->lagrangian_hessian_values(point(), y, 1.0, lg, lh, v); }, reps);
      col.grad = time_us([&] { task->objective_gradient(point(), y, grad); }, reps);
      if (col.n <= dense_up_to) {
        ds::RowMat jac;
        col.dense_j = time_us([&] { task->constraint_jacobian(point(), y, g, h, jac); },
                              std::max(1, reps / 10));
      }
      if (solve) {
        col.exact = run_worker(argv[0], plugin, option, size, "exact");
        col.lbfgs = run_worker(argv[0], plugin, option, size, "limited-memory");
      }
      cols.push_back(col);
    }
    const auto row = [&](const char* label, const std::function<std::string(const Column&)>& f) {
      std::printf("%-44s", label);
      for (const Column& c : cols) std::printf(" %22s", f(c).c_str());
      std::printf("\n");
    };
    const auto fmt = [](const char* f, double v) {
      char b[64];
      std::snprintf(b, sizeof b, f, v);
      return std::string(b);
    };
    std::printf("task plugin %s, size option %s\n", plugin.c_str(), option.c_str());
    row("size option", [](const Column& c) { return c.size; });
    row("n variables", [](const Column& c) { return std::to_string(c.n); });
    row("m constraints", [](const Column& c) { return std::to_string(c.m); });
    row("jacobian non-zeros", [](const Column& c) { return std::to_string(c.jnz); });
    row("hessian non-zeros (lower)", [](const Column& c) { return std::to_string(c.hnz); });
    row("first probe: jacobian_sparsity [s]",
        [&](const Column& c) { return fmt("%.3f", c.probe_j); });
    row("first probe: hessian_sparsity [s]",
        [&](const Column& c) { return fmt("%.3f", c.probe_h); });
    row("constraints [us]", [&](const Column& c) { return fmt("%.2f", c.c); });
    row("constraint_jacobian_values [us]", [&](const Column& c) { return fmt("%.2f", c.jv); });
    row("  / constraints (target <= 20)",
        [&](const Column& c) { return fmt("%.1fx", c.jv / c.c); });
    row("lagrangian_hessian_values [us]", [&](const Column& c) { return fmt("%.2f", c.hv); });
    row("  / constraints (target <= 100)",
        [&](const Column& c) { return fmt("%.1fx", c.hv / c.c); });
    row("objective_gradient [us]", [&](const Column& c) { return fmt("%.2f", c.grad); });
    row("dense constraint_jacobian [us]", [&](const Column& c) {
      return c.dense_j < 0 ? std::string("(not run)") : fmt("%.2f", c.dense_j);
    });
    if (solve) {
      row("ipopt exact: status iter s J viol", [](const Column& c) { return c.exact.line; });
      row("ipopt exact: worker peak RSS [MB]",
          [&](const Column& c) { return fmt("%.1f", c.exact.peak_mb); });
      row("ipopt L-BFGS: status iter s J viol", [](const Column& c) { return c.lbfgs.line; });
      row("ipopt L-BFGS: worker peak RSS [MB]",
          [&](const Column& c) { return fmt("%.1f", c.lbfgs.peak_mb); });
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ds_sparse_scaling: %s\n", e.what());
    return 1;
  }
  return 0;
}
