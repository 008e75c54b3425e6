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
#include <utility>
#include <vector>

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

#include "diffusolve/detail/nested_jet.hpp"

namespace ds {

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

  /// H = sigma d2J + sum lambda_g[i] d2g_i + sum lambda_h[j] d2h_j, exact, by nested Jets:
  /// the inner Jet seeds a chunk of rows, the outer Jet a chunk of columns, and the Lagrangian
  /// is formed as one scalar, so one pass gives a kChunk x kChunk block of H. Only blocks on or
  /// below the diagonal are evaluated; H is returned full and symmetric.
  void lagrangian_hessian(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                          const Vec& lambda_h, Mat& hess) const override {
    using Inner = ceres::Jet<double, kChunk>;
    using J2 = ceres::Jet<Inner, kChunk>;
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    hess.setZero(n, n);
    std::vector<J2> xj(n), gj(mi), hj(me);
    for (int a0 = 0; a0 < n; a0 += kChunk) {
      for (int b0 = 0; b0 <= a0; b0 += kChunk) {
        for (int i = 0; i < n; ++i) {
          Inner v(x[i]);
          if (i >= a0 && i < a0 + kChunk) v.v[i - a0] = 1.0;
          xj[i] = J2(v);
          if (i >= b0 && i < b0 + kChunk) xj[i].v[i - b0] = Inner(1.0);
        }
        J2 lag = derived().template objective<J2, double>(xj.data(), y.data()) * Inner(sigma);
        derived().template constraints<J2, double>(xj.data(), y.data(), gj.data(), hj.data());
        for (int r = 0; r < mi; ++r)
          if (lambda_g[r] != 0.0) lag += gj[r] * Inner(lambda_g[r]);
        for (int r = 0; r < me; ++r)
          if (lambda_h[r] != 0.0) lag += hj[r] * Inner(lambda_h[r]);
        const int wa = std::min(kChunk, n - a0), wb = std::min(kChunk, n - b0);
        for (int a = 0; a < wa; ++a)
          for (int b = 0; b < wb; ++b) hess(a0 + a, b0 + b) = lag.v[b].v[a];
      }
    }
    for (int r = 0; r < n; ++r)
      for (int c = r + 1; c < n; ++c) hess(r, c) = hess(c, r);
  }

  /// Structural lower-triangle sparsity of the Hessian, probed like jacobian_sparsity() with
  /// random multipliers.
  std::vector<std::pair<int, int>> hessian_sparsity() const override {
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    Mat any = Mat::Zero(n, n), hess;
    Rng rng(0x4e55e5ULL);
    Vec x(n), lg(mi), lh(me);
    for (const Vec& y : test_conditions(2)) {
      for (int i = 0; i < n; ++i) x[i] = rng.uniform(spec_.lower[i], spec_.upper[i]);
      for (int i = 0; i < mi; ++i) lg[i] = rng.uniform(0.5, 1.5);
      for (int i = 0; i < me; ++i) lh[i] = rng.uniform(-1.5, 1.5);
      lagrangian_hessian(x, y, 1.0, lg, lh, hess);
      any += hess.cwiseAbs();
    }
    std::vector<std::pair<int, int>> nz;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c <= r; ++c)
        if (any(r, c) != 0.0 || !std::isfinite(any(r, c))) nz.emplace_back(r, c);
    return nz;
  }

  /// Structural sparsity found by probing: the union of non-zeros of exact Jacobians at three
  /// pseudo-random points of the box (Jets give exact zeros for independent variables).
  std::vector<std::pair<int, int>> jacobian_sparsity() const override {
    const int n = spec_.num_variables, m = spec_.num_inequalities + spec_.num_equalities;
    RowMat any = RowMat::Zero(m, n);
    Rng rng(0x5eed5eedULL);
    Vec x(n), g, h;
    RowMat jac;
    const std::vector<Vec> ys = test_conditions(3);
    for (const Vec& y : ys) {
      for (int i = 0; i < n; ++i) x[i] = rng.uniform(spec_.lower[i], spec_.upper[i]);
      constraint_jacobian(x, y, g, h, jac);
      any += jac.cwiseAbs();
    }
    std::vector<std::pair<int, int>> nz;
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < n; ++c)
        if (any(r, c) != 0.0 || !std::isfinite(any(r, c))) nz.emplace_back(r, c);
    return nz;
  }

 protected:
  const Derived& derived() const { return static_cast<const Derived&>(*this); }
  /// Tasks whose dimensions depend on options update spec_ in options_changed().
  TaskSpec spec_;

 private:
  static void seed(const Vec& x, int start, std::vector<Jet>& xj) {
    const int n = static_cast<int>(x.size());
    for (int i = 0; i < n; ++i) {
      xj[i] = Jet(x[i]);
      if (i >= start && i < start + kChunk) xj[i].v[i - start] = 1.0;
    }
  }
};

}  // namespace ds
