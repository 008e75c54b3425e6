// diffusolve/autodiff_task.hpp — write a task's math once, get exact derivatives.
//
// A task author derives from ds::AutoDiffTask<MyTask> (CRTP) and writes two member templates,
// generic in the scalar type T of x and the scalar type P of the condition y:
//
//   template <typename T, typename P> T objective(const T* x, const P* y) const;
//   template <typename T, typename P> void constraints(const T* x, const P* y, T* g, T* h) const;
//
// The framework instantiates them with T = double (values), T = ceres::Jet<double, N> (exact
// first derivatives, forward mode, evaluated in chunks of N variables) and, in a later stage,
// T = P = torch::Tensor (batched, reverse-mode; the CDM violation loss). To keep all three
// possible, the templates must be *straight-line code over T*:
//   - call math functions unqualified after `using std::sin;` etc. so argument-dependent lookup
//     finds ceres:: / at:: overloads (sin, cos, tan, exp, log, sqrt, pow, abs, tanh, ...);
//   - never branch on a value of type T (no `if (x[i] > 0)`, no std::max on T); branching on
//     sizes, options and loop counters is fine;
//   - write inequality constraints as g <= 0 and equalities as h = 0;
//   - make constants of type T with ds::constant(value, like) (not T(value)): for a batched
//     tensor the constant must take the batch shape of `like`.
// Core computes the violation V = sum max(g, 0) + sum |h| itself.
//
// Example (a complete task; see examples/out_of_tree_task/ for it as a plugin):
//
//   class Circle final : public ds::AutoDiffTask<Circle> {
//    public:
//     Circle() : AutoDiffTask(make_spec()) {}
//     // minimise x0 + x1 subject to x0^2 + x1^2 <= y0^2
//     template <typename T, typename P> T objective(const T* x, const P*) const {
//       return x[0] + x[1];
//     }
//     template <typename T, typename P> void constraints(const T* x, const P* y, T* g, T*) const {
//       g[0] = x[0] * x[0] + x[1] * x[1] - y[0] * y[0];
//     }
//     ds::Vec sample_condition(ds::Rng& rng) const override {
//       return ds::Vec::Constant(1, rng.uniform(1.0, 2.0));
//     }
//    private:
//     static ds::TaskSpec make_spec();  // name, n = 2, k = 1, 1 inequality, bounds
//   };
#pragma once

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/isolate.hpp"
#include "diffusolve/task.hpp"

namespace ds {

/// Customisation point for scalar types used in task templates. Specialise it for a new scalar
/// type (the LibTorch instantiation does) to say how a constant of that type is made.
template <class T>
struct ScalarOps {
  /// A constant with the shape of `like` (scalars ignore `like`).
  static T constant(double value, const T& /*like*/) { return T(value); }
};

/// ds::constant(0.0, x[0]): the constant 0 as the scalar type of x[0].
template <class T>
T constant(double value, const T& like) {
  return ScalarOps<T>::constant(value, like);
}

}  // namespace ds

#include "diffusolve/detail/reverse_ad.hpp"

namespace ds {

/// The double value of any scalar a task template sees (double, ceres::Jet, ds::ad::Var), e.g.
/// for an adaptive integrator's step-size control, which must only look at values.
inline double value_of(double v) {
  return v;
}
template <class T, int N>
double value_of(const ceres::Jet<T, N>& j) {
  return value_of(j.a);
}
template <int C>
double value_of(const ad::Var<C>& v) {
  return v.val.a;
}

/// CRTP base that implements the ds::Task derivative interface from the templates of Derived.
/// kChunk is the number of variables seeded per forward pass (Jet width).
template <class Derived, int kChunk = 16>
class AutoDiffTask : public Task {
 public:
  using Jet = ceres::Jet<double, kChunk>;

  explicit AutoDiffTask(TaskSpec spec) : spec_(std::move(spec)) {}

  const TaskSpec& spec() const override { return spec_; }

  double objective(const Vec& x, const Vec& y) const override {
    return derived().template objective<double, double>(x.data(), y.data());
  }

  void constraints(const Vec& x, const Vec& y, Vec& g, Vec& h) const override {
    g.resize(spec_.num_inequalities);
    h.resize(spec_.num_equalities);
    derived().template constraints<double, double>(x.data(), y.data(), g.data(), h.data());
  }

  // First-order paths are flattened (everything inlined into one function): GCC otherwise stops
  // inlining the small Jet kernels once a translation unit's inline budget is spent (the
  // nested-Jet Hessian instantiation spends it), which costs ~4x on the Jacobian. The Hessian
  // path is not flattened: that would multiply compile time by ~10.
  [[gnu::flatten]] double objective_gradient(const Vec& x, const Vec& y, Vec& grad) const override {
    const int n = spec_.num_variables;
    grad.resize(n);
    std::vector<Jet> xj(n);
    double value = 0.0;
    for (int start = 0; start < n; start += kChunk) {
      seed(x, start, xj);
      const Jet f = derived().template objective<Jet, double>(xj.data(), y.data());
      value = f.a;
      for (int c = 0; c < kChunk && start + c < n; ++c) grad[start + c] = f.v[c];
    }
    return value;
  }

  [[gnu::flatten]] void constraint_jacobian(const Vec& x, const Vec& y, Vec& g, Vec& h,
                                            RowMat& jac) const override {
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    g.resize(mi);
    h.resize(me);
    jac.resize(mi + me, n);
    std::vector<Jet> xj(n), gj(mi), hj(me);
    for (int start = 0; start < n; start += kChunk) {
      seed(x, start, xj);
      derived().template constraints<Jet, double>(xj.data(), y.data(), gj.data(), hj.data());
      const int width = std::min(kChunk, n - start);
      for (int r = 0; r < mi; ++r) {
        g[r] = gj[r].a;
        for (int c = 0; c < width; ++c) jac(r, start + c) = gj[r].v[c];
      }
      for (int r = 0; r < me; ++r) {
        h[r] = hj[r].a;
        for (int c = 0; c < width; ++c) jac(mi + r, start + c) = hj[r].v[c];
      }
    }
  }

  /// Exact second derivatives are always available from the templates (forward over forward).
  bool has_lagrangian_hessian() const override { return true; }

  /// H = sigma d2J + sum lambda_g[i] d2g_i + sum lambda_h[j] d2h_j, exact, by forward over
  /// reverse: the templates run once per chunk of kChunk variables on ds::ad::Var (a taped
  /// reverse-mode scalar over first-order Jets seeded on that chunk); the Lagrangian is formed
  /// as one scalar and one reverse sweep gives kChunk columns of H. H is returned symmetric.
  void lagrangian_hessian(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                          const Vec& lambda_h, Mat& hess) const override {
    using V = ad::Var<kChunk>;
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    hess.setZero(n, n);
    auto& tape = ad::Tape<kChunk>::get();
    std::vector<V> xv(n), gv(mi), hv(me);
    for (int start = 0; start < n; start += kChunk) {
      tape.clear();
      for (int i = 0; i < n; ++i) {
        Jet v(x[i]);
        if (i >= start && i < start + kChunk) v.v[i - start] = 1.0;
        xv[i] = V::input(v);  // tape nodes 0..n-1
      }
      V lag = derived().template objective<V, double>(xv.data(), y.data()) * sigma;
      derived().template constraints<V, double>(xv.data(), y.data(), gv.data(), hv.data());
      for (int r = 0; r < mi; ++r)
        if (lambda_g[r] != 0.0) lag += gv[r] * lambda_g[r];
      for (int r = 0; r < me; ++r)
        if (lambda_h[r] != 0.0) lag += hv[r] * lambda_h[r];
      if (lag.idx < 0) continue;  // the Lagrangian does not depend on x
      const std::vector<Jet> adj = ad::adjoints<kChunk>(lag.idx);
      const int width = std::min(kChunk, n - start);
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < width; ++k) hess(i, start + k) = adj[i].v[k];
    }
    tape.clear();
    hess = 0.5 * (hess + hess.transpose()).eval();
  }

  /// Structural lower-triangle sparsity of the Hessian, probed like jacobian_sparsity() with
  /// random multipliers. Computed once per option setting (solvers ask for it every solve).
  std::vector<std::pair<int, int>> hessian_sparsity() const override {
    return cached(hessian_nz_, [this] { return probe_hessian_sparsity(); });
  }

  /// Structural sparsity found by probing: the union of non-zeros of exact Jacobians at three
  /// pseudo-random points of the box (Jets give exact zeros for independent variables).
  /// Computed once per option setting.
  std::vector<std::pair<int, int>> jacobian_sparsity() const override {
    return cached(jacobian_nz_, [this] { return probe_jacobian_sparsity(); });
  }

 protected:
  const Derived& derived() const { return static_cast<const Derived&>(*this); }
  /// Tasks whose dimensions depend on options update spec_ in options_changed().
  TaskSpec spec_;

 private:
  struct SparsityCache {
    std::mutex mutex;
    bool valid = false;
    std::map<std::string, std::string> options;  // the option values it was computed for
    std::vector<std::pair<int, int>> entries;
  };

  template <class F>
  std::vector<std::pair<int, int>> cached(SparsityCache& cache, F&& compute) const {
    std::lock_guard<std::mutex> lock(cache.mutex);
    std::map<std::string, std::string> key = options_.values();
    if (!cache.valid || cache.options != key) {
      cache.entries = compute();
      cache.options = std::move(key);
      cache.valid = true;
    }
    return cache.entries;
  }

  // Calls probe(y) on the first `wanted` test conditions where it works: a task whose evaluation
  // throws, crashes or hangs on some conditions must not fail every solve. Each condition is
  // tried first in a throw-away child process (run_isolated), so a segfault or a hang there only
  // skips the condition; then probe(y) runs here. Throws the last error when none of
  // 4 * wanted conditions works.
  template <class F>
  void probe_points(int wanted, F&& probe) const {
    constexpr double kProbeLimitS = 10.0;  // per condition, in the child (a probe takes ms)
    int ok = 0;
    std::string error;
    for (const Vec& y : test_conditions(4 * wanted)) {
      const IsolatedOutcome trial = run_isolated([&] { probe(y); }, kProbeLimitS);
      if (!trial.ok) {
        error = trial.what;
        continue;
      }
      try {
        probe(y);
        if (++ok == wanted) return;
      } catch (const std::exception& e) {
        error = e.what();
      }
    }
    if (ok == 0) throw std::runtime_error("sparsity probe failed at every point: " + error);
  }

  std::vector<std::pair<int, int>> probe_hessian_sparsity() const {
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    Mat any = Mat::Zero(n, n), hess;
    Rng rng(0x4e55e5ULL);
    Vec x(n), lg(mi), lh(me);
    probe_points(2, [&](const Vec& y) {
      for (int i = 0; i < n; ++i) x[i] = rng.uniform(spec_.lower[i], spec_.upper[i]);
      for (int i = 0; i < mi; ++i) lg[i] = rng.uniform(0.5, 1.5);
      for (int i = 0; i < me; ++i) lh[i] = rng.uniform(-1.5, 1.5);
      lagrangian_hessian(x, y, 1.0, lg, lh, hess);
      any += hess.cwiseAbs();
    });
    std::vector<std::pair<int, int>> nz;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c <= r; ++c)
        if (any(r, c) != 0.0 || !std::isfinite(any(r, c))) nz.emplace_back(r, c);
    return nz;
  }

  std::vector<std::pair<int, int>> probe_jacobian_sparsity() const {
    const int n = spec_.num_variables, m = spec_.num_inequalities + spec_.num_equalities;
    RowMat any = RowMat::Zero(m, n);
    Rng rng(0x5eed5eedULL);
    Vec x(n), g, h;
    RowMat jac;
    probe_points(3, [&](const Vec& y) {
      for (int i = 0; i < n; ++i) x[i] = rng.uniform(spec_.lower[i], spec_.upper[i]);
      constraint_jacobian(x, y, g, h, jac);
      any += jac.cwiseAbs();
    });
    std::vector<std::pair<int, int>> nz;
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < n; ++c)
        if (any(r, c) != 0.0 || !std::isfinite(any(r, c))) nz.emplace_back(r, c);
    return nz;
  }

  mutable SparsityCache jacobian_nz_, hessian_nz_;

  static void seed(const Vec& x, int start, std::vector<Jet>& xj) {
    const int n = static_cast<int>(x.size());
    for (int i = 0; i < n; ++i) {
      xj[i] = Jet(x[i]);
      if (i >= start && i < start + kChunk) xj[i].v[i - start] = 1.0;
    }
  }
};

}  // namespace ds
