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
// Large, structured tasks (issue 18). The same two templates give a sparse path at no extra
// effort: jacobian_sparsity() / hessian_sparsity() come from a structural probe (the templates
// on ds::sparse::Dep, a value plus its dependency set: O(nnz), no dense accumulator), once per
// option setting; constraint_jacobian_values() runs one Jet pass per kChunk column colours
// (Curtis-Powell-Reid) and lagrangian_hessian_values() one second-order pass per kHessianChunk
// colours. A collocation or multiple-shooting task of any length needs one pass of each:
// examples/cartpole_collocation (n = 5,000) has 8 colours at any N (bench/sparse_scaling.sh
// measures the costs). The dense calls stay for small tasks and SLSQP.
// Solvers that take sparse derivatives (ipopt) use the sparse path for every task.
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
//    private:
//     static ds::TaskSpec make_spec();  // name, n = 2, k = 1, 1 inequality, bounds, y0 in [1, 2]
//   };
//
// Conditions are drawn uniformly in the spec's condition box unless the task overrides
// sample_condition; rollout, scene, diagnostics and condition rules are capabilities a task adds
// by deriving from ds::Rollout, ds::SceneView, ds::Diagnostics, ds::ConditionRules (task.hpp).
//
//   class Circle final : public ds::AutoDiffTask<Circle>, public ds::Rollout { ... };
#pragma once

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "diffusolve/isolate.hpp"
#include "diffusolve/sparsity.hpp"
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
#include "diffusolve/detail/sparse_ad.hpp"

namespace ds {

/// The double value of any scalar a task template sees (double, ceres::Jet, ds::ad::Var and the
/// sparse path's ds::sparse::Dep and ds::sparse::Jet2), e.g.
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
inline double value_of(const sparse::Dep& v) {
  return v.a;
}
template <int W>
double value_of(const sparse::Jet2<W>& v) {
  return v.a;
}

/// CRTP base that implements the ds::Task derivative interface from the templates of Derived.
/// kChunk is the number of directions seeded per forward pass (Jet width). kHessianChunk is the
/// width of the second-order forward scalar of the sparse Hessian (see lagrangian_hessian_values).
///
/// Two derivative paths, both exact:
///  - dense (constraint_jacobian, lagrangian_hessian): m x n and n x n matrices, ceil(n / kChunk)
///    passes. For small tasks and dense solvers (SLSQP).
///  - sparse (jacobian_sparsity + constraint_jacobian_values, hessian_sparsity +
///    lagrangian_hessian_values): values in the pattern only, costing what the structure costs.
///    The pattern comes from a structural probe (ds::sparse::Dep: value + dependency set,
///    O(nnz) per evaluation, no dense accumulator) at a few points, then the entries that are
///    numerically non-zero there; computed once per option setting. Columns are coloured
///    (Curtis-Powell-Reid, diffusolve/sparsity.hpp) and one Jet pass per kChunk colours gives
///    the whole Jacobian: a collocation task of any length needs one or two passes.
/// A task that overrides the dense constraint_jacobian (hand-written or chained derivatives)
/// keeps it: the sparse path then gathers from it, and its pattern is probed densely as before.
/// Likewise for lagrangian_hessian.
template <class Derived, int kChunk = 16, int kHessianChunk = 8>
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
  // nested-Jet Hessian instantiation spends it), which costs ~4x on the Jacobian. Only the
  // functions that hold a Jet pass are flattened, never one that may run a structural probe or a
  // tape of the whole Lagrangian: either multiplies a task's compile time by ~10.
  /// J and its gradient. n <= kChunk: one forward Jet pass; larger n: one reverse sweep over a
  /// tape of the objective (ds::ad::Var<1>), which costs a few objective evaluations whatever n.
  [[gnu::flatten]] double objective_gradient(const Vec& x, const Vec& y, Vec& grad) const override {
    const int n = spec_.num_variables;
    if (n > kChunk) return reverse_gradient(x, y, grad);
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
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    hess.setZero(n, n);
    auto& tape = ad::Tape<kChunk>::get();
    LagrangianTape t(n, mi, me);
    for (int start = 0; start < n; start += kChunk) {
      const int node = tape_lagrangian(t, x, y, sigma, lambda_g, lambda_h, true, [&](int i) {
        return i >= start && i < start + kChunk ? i - start : -1;
      });
      if (node < 0) continue;  // the Lagrangian does not depend on x
      const std::vector<Jet>& adj = ad::adjoints<kChunk>(node);
      const int width = std::min(kChunk, n - start);
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < width; ++k) hess(i, start + k) = adj[i].v[k];
    }
    tape.clear();
    hess = 0.5 * (hess + hess.transpose()).eval();
  }

  /// Structural lower-triangle sparsity of the Hessian (see the class comment), probed with
  /// random multipliers at two points. Computed once per option setting.
  std::vector<std::pair<int, int>> hessian_sparsity() const override {
    if constexpr (overrides_dense_hessian()) {
      return *dense_hessian_pattern();
    } else {
      return hessian_analysis()->pattern;
    }
  }

  /// Structural sparsity of the Jacobian of [g; h] (see the class comment): the entries that are
  /// non-zero at three pseudo-random points of the box among those the structural probe finds.
  /// Computed once per option setting.
  std::vector<std::pair<int, int>> jacobian_sparsity() const override {
    if constexpr (overrides_dense_jacobian()) {
      return *dense_jacobian_pattern();
    } else {
      return jacobian_analysis()->pattern;
    }
  }

  /// Compressed Jacobian: ceil(colours / kChunk) Jet passes over the constraints, values read
  /// directly from the seeded components. Bit for bit the entries of the dense path.
  void constraint_jacobian_values(const Vec& x, const Vec& y, Vec& g, Vec& h,
                                  Vec& values) const override {
    if constexpr (overrides_dense_jacobian()) {
      gather_dense_jacobian(x, y, g, h, values);
    } else {
      const auto a = jacobian_analysis();
      compressed_jacobian(*a, x, y, g, h, values);
    }
  }

  /// The lower triangle of H in hessian_sparsity()'s order. When the Jacobian's column colours
  /// fit in kHessianChunk, one pass of the constraints on a second-order forward scalar
  /// (ds::sparse::Jet2) seeded with those colours gives every row's own Hessian (each row's
  /// variables have distinct colours), and the objective's Hessian comes from a tape of the
  /// objective alone; otherwise forward-over-reverse tapes of the whole Lagrangian, one per
  /// kChunk colours of the Hessian's own column colouring.
  void lagrangian_hessian_values(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                                 const Vec& lambda_h, Vec& values) const override {
    if constexpr (overrides_dense_hessian()) {
      gather_dense_hessian(x, y, sigma, lambda_g, lambda_h, values);
    } else {
      const auto a = hessian_analysis();
      sparse_hessian(*a, x, y, sigma, lambda_g, lambda_h, values);
    }
  }

  /// Number of colours of the Jacobian pattern's columns (the sparse path's Jet passes are
  /// ceil(colours / kChunk)); 0 when the task keeps its own dense Jacobian. For benchmarks.
  int jacobian_colours() const {
    if constexpr (overrides_dense_jacobian()) {
      return 0;
    } else {
      return jacobian_analysis()->colours;
    }
  }

 protected:
  const Derived& derived() const { return static_cast<const Derived&>(*this); }
  /// Tasks whose dimensions depend on options update spec_ in options_changed().
  TaskSpec spec_;

 private:
  // Whether Derived declares its own dense derivatives (the type of &Derived::f names the class
  // that declares f). Evaluated in member bodies, where Derived is complete.
  static constexpr bool overrides_dense_jacobian() {
    using Base = void (AutoDiffTask::*)(const Vec&, const Vec&, Vec&, Vec&, RowMat&) const;
    return !std::is_same_v<decltype(&Derived::constraint_jacobian), Base>;
  }
  static constexpr bool overrides_dense_hessian() {
    using Base =
        void (AutoDiffTask::*)(const Vec&, const Vec&, double, const Vec&, const Vec&, Mat&) const;
    return !std::is_same_v<decltype(&Derived::lagrangian_hessian), Base>;
  }

  struct SparsityCache {
    std::mutex mutex;
    bool valid = false;
    std::map<std::string, std::string> options;  // the option values it was computed for
    std::shared_ptr<const std::vector<std::pair<int, int>>> entries;
  };

  template <class F>
  std::shared_ptr<const std::vector<std::pair<int, int>>> cached(SparsityCache& cache,
                                                                 F&& compute) const {
    std::lock_guard<std::mutex> lock(cache.mutex);
    std::map<std::string, std::string> key = options_.values();
    if (!cache.valid || cache.options != key) {
      cache.entries = std::make_shared<const std::vector<std::pair<int, int>>>(compute());
      cache.options = std::move(key);
      cache.valid = true;
    }
    return cache.entries;
  }

  std::shared_ptr<const std::vector<std::pair<int, int>>> dense_jacobian_pattern() const {
    return cached(jacobian_nz_, [this] { return probe_jacobian_sparsity(); });
  }
  std::shared_ptr<const std::vector<std::pair<int, int>>> dense_hessian_pattern() const {
    return cached(hessian_nz_, [this] { return probe_hessian_sparsity(); });
  }

  // The sparse values of a task with its own dense derivatives: the dense matrix (in a buffer
  // kept per thread: a fresh m x n matrix per call costs its page faults, and an mmap/munmap
  // pair under AddressSanitizer) gathered at the cached pattern (not copied per call).
  void gather_dense_jacobian(const Vec& x, const Vec& y, Vec& g, Vec& h, Vec& values) const {
    thread_local RowMat jac;
    derived().constraint_jacobian(x, y, g, h, jac);
    check_dense_shape(jac, spec_.num_inequalities + spec_.num_equalities, "constraint_jacobian");
    const auto nz = dense_jacobian_pattern();
    values.resize(static_cast<Eigen::Index>(nz->size()));
    for (std::size_t k = 0; k < nz->size(); ++k) values[k] = jac((*nz)[k].first, (*nz)[k].second);
  }
  void gather_dense_hessian(const Vec& x, const Vec& y, double sigma, const Vec& lambda_g,
                            const Vec& lambda_h, Vec& values) const {
    thread_local Mat hess;
    derived().lagrangian_hessian(x, y, sigma, lambda_g, lambda_h, hess);
    check_dense_shape(hess, spec_.num_variables, "lagrangian_hessian");
    const auto nz = dense_hessian_pattern();
    values.resize(static_cast<Eigen::Index>(nz->size()));
    for (std::size_t k = 0; k < nz->size(); ++k) values[k] = hess((*nz)[k].first, (*nz)[k].second);
  }
  template <class M>
  void check_dense_shape(const M& m, int rows, const char* what) const {
    if (m.rows() != rows || m.cols() != spec_.num_variables)
      throw InvalidInput("task '" + spec_.name + "': " + what + " returned a " +
                         std::to_string(m.rows()) + " x " + std::to_string(m.cols()) +
                         " matrix, expected " + std::to_string(rows) + " x " +
                         std::to_string(spec_.num_variables));
  }

  // --- the sparse path ---------------------------------------------------------------------

  struct JacobianAnalysis {
    SparsityPattern pattern;                   // reported entries, row-major
    std::vector<int> entry_row, entry_colour;  // per entry: row, colour of its column
    std::vector<int> colour;                   // per column (structural pattern), -1: none
    int colours = 0;
  };
  struct HessianAnalysis {
    SparsityPattern pattern;  // reported lower-triangle entries, row-major
    bool row_wise = false;    // Jet2 over the Jacobian colours (else Lagrangian tapes)
    // row_wise: Jacobian colouring, and per constraint row the (lane a, lane b, target) triples
    std::vector<int> jcolour;
    int jcolours = 0;
    std::vector<int> pair_ptr, pair_a, pair_b, pair_target;
    // the objective's (row_wise) or the Lagrangian's (tapes) Hessian column colouring, and per
    // entry handled by a tape: row, column, target
    std::vector<int> tcolour;
    int tcolours = 0;
    std::vector<int> tape_r, tape_c, tape_target;
  };
  template <class A>
  struct AnalysisCache {
    std::mutex mutex;
    std::map<std::string, std::string> options;
    std::shared_ptr<const A> value;
  };

  template <class A, class F>
  std::shared_ptr<const A> analysed(AnalysisCache<A>& cache, F&& compute) const {
    std::lock_guard<std::mutex> lock(cache.mutex);
    std::map<std::string, std::string> key = options_.values();
    if (!cache.value || cache.options != key) {
      cache.value = std::make_shared<const A>(compute());
      cache.options = std::move(key);
    }
    return cache.value;
  }

  std::shared_ptr<const JacobianAnalysis> jacobian_analysis() const {
    return analysed(jacobian_analysis_, [this] { return analyse_jacobian(); });
  }
  std::shared_ptr<const HessianAnalysis> hessian_analysis() const {
    return analysed(hessian_analysis_, [this] { return analyse_hessian(); });
  }

  // One structural evaluation: merges every output's dependency set into rows (size m).
  void structural_constraints(const Vec& x, const Vec& y,
                              std::vector<std::vector<int>>& rows) const {
    using sparse::Dep;
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    std::vector<Dep> xd(n), gd(mi), hd(me);
    for (int i = 0; i < n; ++i) xd[i] = Dep::variable(x[i], i);
    derived().template constraints<Dep, double>(xd.data(), y.data(), gd.data(), hd.data());
    for (int r = 0; r < mi + me; ++r)
      rows[r] = Dep::merge(rows[r], r < mi ? gd[r].d : hd[r - mi].d);
  }

  static SparsityPattern pattern_of_rows(const std::vector<std::vector<int>>& rows) {
    SparsityPattern p;
    for (std::size_t r = 0; r < rows.size(); ++r)
      for (int c : rows[r]) p.emplace_back(static_cast<int>(r), c);
    return p;
  }

  JacobianAnalysis analyse_jacobian() const {
    const int n = spec_.num_variables, m = spec_.num_inequalities + spec_.num_equalities;
    std::vector<std::vector<int>> rows(m);
    std::vector<std::pair<Vec, Vec>> points;
    Rng rng(0x5eed5eedULL);  // the points of the dense probe (probe_jacobian_sparsity)
    Vec x(n);
    probe_points(3, [&](const Vec& y) {
      for (int i = 0; i < n; ++i) x[i] = rng.uniform(spec_.lower[i], spec_.upper[i]);
      structural_constraints(x, y, rows);
      points.emplace_back(x, y);
    });
    JacobianAnalysis a;
    a.pattern = pattern_of_rows(rows);
    const ColumnColouring cc = colour_columns(n, a.pattern);
    a.colour = cc.colour;
    a.colours = cc.count;
    for (const auto& [r, c] : a.pattern) {
      a.entry_row.push_back(r);
      a.entry_colour.push_back(a.colour[c]);
    }
    // Keep the entries that are non-zero (or not finite) at one of the points.
    std::vector<char> keep(a.pattern.size(), 0);
    Vec g, h, v;
    for (const auto& [px, py] : points) {
      compressed_jacobian(a, px, py, g, h, v);
      for (Eigen::Index k = 0; k < v.size(); ++k)
        if (v[k] != 0.0 || !std::isfinite(v[k])) keep[k] = 1;
    }
    JacobianAnalysis out;
    out.colour = std::move(a.colour);
    out.colours = a.colours;
    for (std::size_t k = 0; k < keep.size(); ++k)
      if (keep[k]) {
        out.pattern.push_back(a.pattern[k]);
        out.entry_row.push_back(a.entry_row[k]);
        out.entry_colour.push_back(a.entry_colour[k]);
      }
    return out;
  }

  // Flattened, as the dense first-order path; the callers are not, since flattening a caller
  // also inlines the structural probe it may run (jacobian_analysis): that made two_car.cpp's
  // compile 10x longer (13 -> 130 s).
  [[gnu::flatten]] void compressed_jacobian(const JacobianAnalysis& a, const Vec& x, const Vec& y,
                                            Vec& g, Vec& h, Vec& values) const {
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    g.resize(mi);
    h.resize(me);
    values.resize(static_cast<Eigen::Index>(a.entry_row.size()));
    thread_local std::vector<Jet> xj, gj, hj;
    xj.resize(n);
    gj.resize(mi);
    hj.resize(me);
    const int passes = std::max(1, (a.colours + kChunk - 1) / kChunk);
    for (int pass = 0; pass < passes; ++pass) {
      const int start = pass * kChunk;
      for (int i = 0; i < n; ++i) {
        xj[i] = Jet(x[i]);
        const int c = a.colour[i] - start;
        if (c >= 0 && c < kChunk) xj[i].v[c] = 1.0;
      }
      derived().template constraints<Jet, double>(xj.data(), y.data(), gj.data(), hj.data());
      if (pass == 0) {
        for (int r = 0; r < mi; ++r) g[r] = gj[r].a;
        for (int r = 0; r < me; ++r) h[r] = hj[r].a;
      }
      const std::size_t count = a.entry_row.size();
      for (std::size_t k = 0; k < count; ++k) {
        const int c = a.entry_colour[k] - start;
        if (c < 0 || c >= kChunk) continue;
        const int r = a.entry_row[k];
        values[static_cast<Eigen::Index>(k)] = r < mi ? gj[r].v[c] : hj[r - mi].v[c];
      }
    }
  }

  // The Hessian's structure in three steps: the patterns taped at probe points, the colourings
  // and index maps over them, then the entries that are zero at every point dropped.
  struct HessianProbe {
    std::vector<std::vector<int>> rows;  // each constraint row's variables
    SparsityPattern objective, constraints;
    struct Point {
      Vec x, y, lg, lh;
    };
    std::vector<Point> points;
  };

  HessianAnalysis analyse_hessian() const {
    const HessianProbe probe = probe_hessian();
    return prune_hessian(hessian_maps(probe), probe);
  }

  HessianProbe probe_hessian() const {
    using sparse::Dep;
    using sparse::Recorder;
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    HessianProbe pr;
    std::vector<std::vector<int>>& rows = pr.rows;
    rows.resize(static_cast<std::size_t>(mi + me));
    Recorder rec_objective, rec_constraints;
    Rng rng(0x4e55e5ULL);  // the points of the dense probe (probe_hessian_sparsity)
    Vec x(n), lg(mi), lh(me);
    probe_points(2, [&](const Vec& y) {
      for (int i = 0; i < n; ++i) x[i] = rng.uniform(spec_.lower[i], spec_.upper[i]);
      for (int i = 0; i < mi; ++i) lg[i] = rng.uniform(0.5, 1.5);
      for (int i = 0; i < me; ++i) lh[i] = rng.uniform(-1.5, 1.5);
      {
        std::vector<Dep> xd(n);
        for (int i = 0; i < n; ++i) xd[i] = Dep::variable(x[i], i);
        Recorder::Scope scope(&rec_objective);
        (void)derived().template objective<Dep, double>(xd.data(), y.data());
      }
      {
        Recorder::Scope scope(&rec_constraints);
        structural_constraints(x, y, rows);
      }
      pr.points.push_back({x, y, lg, lh});
    });
    pr.objective = rec_objective.lower_pairs(n);
    pr.constraints = rec_constraints.lower_pairs(n);
    return pr;
  }

  HessianAnalysis hessian_maps(const HessianProbe& pr) const {
    const int n = spec_.num_variables, m = spec_.num_inequalities + spec_.num_equalities;
    const SparsityPattern& obj = pr.objective;
    const SparsityPattern& con = pr.constraints;
    const std::vector<std::vector<int>>& rows = pr.rows;
    HessianAnalysis a;
    std::set_union(obj.begin(), obj.end(), con.begin(), con.end(), std::back_inserter(a.pattern));
    const auto target = [&](int r, int c) {
      const auto it = std::lower_bound(a.pattern.begin(), a.pattern.end(), std::make_pair(r, c));
      return it != a.pattern.end() && *it == std::make_pair(r, c)
                 ? static_cast<int>(it - a.pattern.begin())
                 : -1;
    };
    const ColumnColouring jc = colour_columns(n, pattern_of_rows(rows));
    a.row_wise = jc.count <= kHessianChunk;
    const SparsityPattern& taped = a.row_wise ? obj : a.pattern;
    if (a.row_wise) {
      a.jcolour = jc.colour;
      a.jcolours = jc.count;
      a.pair_ptr.assign(1, 0);
      for (int i = 0; i < m; ++i) {
        const std::vector<int>& vars = rows[i];
        for (std::size_t p = 0; p < vars.size(); ++p)
          for (std::size_t q = 0; q <= p; ++q) {
            const int t = target(vars[p], vars[q]);
            if (t < 0) continue;
            a.pair_a.push_back(a.jcolour[vars[p]]);
            a.pair_b.push_back(a.jcolour[vars[q]]);
            a.pair_target.push_back(t);
          }
        a.pair_ptr.push_back(static_cast<int>(a.pair_target.size()));
      }
    }
    const ColumnColouring tc = colour_columns(n, symmetric_from_lower(taped));
    a.tcolour = tc.colour;
    a.tcolours = tc.count;
    for (const auto& [r, c] : taped) {
      a.tape_r.push_back(r);
      a.tape_c.push_back(c);
      a.tape_target.push_back(target(r, c));
    }
    return a;
  }

  HessianAnalysis prune_hessian(HessianAnalysis a, const HessianProbe& pr) const {
    const int m = spec_.num_inequalities + spec_.num_equalities;
    // Keep the entries that are non-zero (or not finite) at one of the points.
    std::vector<char> keep(a.pattern.size(), 0);
    Vec v;
    for (const auto& pt : pr.points) {
      sparse_hessian(a, pt.x, pt.y, 1.0, pt.lg, pt.lh, v);
      for (Eigen::Index k = 0; k < v.size(); ++k)
        if (v[k] != 0.0 || !std::isfinite(v[k])) keep[k] = 1;
    }
    std::vector<int> remap(a.pattern.size(), -1);
    HessianAnalysis out;
    for (std::size_t k = 0; k < keep.size(); ++k)
      if (keep[k]) {
        remap[k] = static_cast<int>(out.pattern.size());
        out.pattern.push_back(a.pattern[k]);
      }
    out.row_wise = a.row_wise;
    out.jcolour = std::move(a.jcolour);
    out.jcolours = a.jcolours;
    out.pair_ptr.assign(1, 0);
    for (int i = 0; a.row_wise && i < m; ++i) {
      for (int k = a.pair_ptr[i]; k < a.pair_ptr[i + 1]; ++k) {
        const int t = remap[a.pair_target[k]];
        if (t < 0) continue;
        out.pair_a.push_back(a.pair_a[k]);
        out.pair_b.push_back(a.pair_b[k]);
        out.pair_target.push_back(t);
      }
      out.pair_ptr.push_back(static_cast<int>(out.pair_target.size()));
    }
    out.tcolour = std::move(a.tcolour);
    out.tcolours = a.tcolours;
    for (std::size_t k = 0; k < a.tape_target.size(); ++k) {
      const int t = remap[a.tape_target[k]];
      if (t < 0) continue;
      out.tape_r.push_back(a.tape_r[k]);
      out.tape_c.push_back(a.tape_c[k]);
      out.tape_target.push_back(t);
    }
    return out;
  }

  // Every row's own Hessian from one second-order pass seeded with the Jacobian colours, added
  // into values. Flattened, as the first-order paths, for the Jet2 kernels; the taped pass below
  // is not (flattening the whole Hessian made a task's compile ~10x longer: quadrotor.cpp 35 s
  // -> 340 s at -O3).
  [[gnu::flatten]] void row_hessians(const HessianAnalysis& a, const Vec& x, const Vec& y,
                                     const Vec& lambda_g, const Vec& lambda_h, Vec& values) const {
    using J2 = sparse::Jet2<kHessianChunk>;
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    thread_local std::vector<J2> xs, gs, hs;
    xs.resize(n);
    gs.resize(mi);
    hs.resize(me);
    for (int i = 0; i < n; ++i) {
      xs[i] = J2(x[i]);
      if (a.jcolour[i] >= 0) xs[i].g[a.jcolour[i]] = 1.0;
    }
    derived().template constraints<J2, double>(xs.data(), y.data(), gs.data(), hs.data());
    for (int r = 0; r < mi + me; ++r) {
      const double l = r < mi ? lambda_g[r] : lambda_h[r - mi];
      if (l == 0.0) continue;
      const J2& c = r < mi ? gs[r] : hs[r - mi];
      for (int k = a.pair_ptr[r]; k < a.pair_ptr[r + 1]; ++k)
        values[a.pair_target[k]] += l * c.h(a.pair_a[k], a.pair_b[k]);
    }
  }

  /// The taped variables of one forward-over-reverse pass (x, g, h on ds::ad::Var).
  struct LagrangianTape {
    std::vector<ad::Var<kChunk>> xv, gv, hv;
    LagrangianTape(int n, int mi, int me) { resize(n, mi, me); }
    void resize(int n, int mi, int me) {
      xv.resize(n);
      gv.resize(mi);
      hv.resize(me);
    }
  };

  /// Tapes sigma J + (with_constraints: lambda_g . g + lambda_h . h) at x, with x_i seeded in
  /// direction seed(i) of the Jets (-1: none); the tape is cleared first and its nodes 0..n-1
  /// are x. Returns the Lagrangian's tape node, -1 when it does not depend on x.
  template <class Seed>
  int tape_lagrangian(LagrangianTape& t, const Vec& x, const Vec& y, double sigma,
                      const Vec& lambda_g, const Vec& lambda_h, bool with_constraints,
                      const Seed& seed) const {
    using V = ad::Var<kChunk>;
    ad::Tape<kChunk>::get().clear();
    for (int i = 0; i < spec_.num_variables; ++i) {
      Jet v(x[i]);
      if (const int d = seed(i); d >= 0) v.v[d] = 1.0;
      t.xv[i] = V::input(v);
    }
    V lag = derived().template objective<V, double>(t.xv.data(), y.data()) * sigma;
    if (with_constraints) {
      derived().template constraints<V, double>(t.xv.data(), y.data(), t.gv.data(), t.hv.data());
      for (int r = 0; r < spec_.num_inequalities; ++r)
        if (lambda_g[r] != 0.0) lag += t.gv[r] * lambda_g[r];
      for (int r = 0; r < spec_.num_equalities; ++r)
        if (lambda_h[r] != 0.0) lag += t.hv[r] * lambda_h[r];
    }
    return lag.idx;
  }

  void sparse_hessian(const HessianAnalysis& a, const Vec& x, const Vec& y, double sigma,
                      const Vec& lambda_g, const Vec& lambda_h, Vec& values) const {
    const int n = spec_.num_variables, mi = spec_.num_inequalities, me = spec_.num_equalities;
    values.setZero(static_cast<Eigen::Index>(a.pattern.size()));
    if (a.row_wise) row_hessians(a, x, y, lambda_g, lambda_h, values);
    if (a.tcolours == 0 || (a.row_wise && sigma == 0.0)) return;
    // Forward-over-reverse tapes, kChunk colours of the taped pattern per pass: the objective
    // alone (row_wise) or the whole Lagrangian. Entry (r, c) = 0.5 (H(r, c) + H(c, r)).
    auto& tape = ad::Tape<kChunk>::get();
    thread_local LagrangianTape t(0, 0, 0);
    t.resize(n, mi, me);
    for (int start = 0; start < a.tcolours; start += kChunk) {
      const int node = tape_lagrangian(t, x, y, sigma, lambda_g, lambda_h, !a.row_wise, [&](int i) {
        const int c = a.tcolour[i] - start;
        return c >= 0 && c < kChunk ? c : -1;
      });
      if (node < 0) continue;  // the Lagrangian does not depend on x
      const std::vector<Jet>& adj = ad::adjoints<kChunk>(node);
      for (std::size_t k = 0; k < a.tape_target.size(); ++k) {
        const int r = a.tape_r[k], c = a.tape_c[k];
        const int cc = a.tcolour[c] - start, cr = a.tcolour[r] - start;
        if (cc >= 0 && cc < kChunk) values[a.tape_target[k]] += 0.5 * adj[r].v[cc];
        if (cr >= 0 && cr < kChunk) values[a.tape_target[k]] += 0.5 * adj[c].v[cr];
      }
    }
    tape.clear();
  }

  double reverse_gradient(const Vec& x, const Vec& y, Vec& grad) const {
    using V1 = ad::Var<1>;
    const int n = spec_.num_variables;
    auto& tape = ad::Tape<1>::get();
    tape.clear();
    thread_local std::vector<V1> xv;
    xv.resize(n);
    for (int i = 0; i < n; ++i) xv[i] = V1::input(ceres::Jet<double, 1>(x[i]));
    const V1 f = derived().template objective<V1, double>(xv.data(), y.data());
    grad.setZero(n);
    if (f.idx >= 0) {
      const std::vector<ceres::Jet<double, 1>>& adj = ad::adjoints<1>(f.idx);
      for (int i = 0; i < n; ++i) grad[i] = adj[i].a;
    }
    tape.clear();
    return f.val.a;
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
  mutable AnalysisCache<JacobianAnalysis> jacobian_analysis_;
  mutable AnalysisCache<HessianAnalysis> hessian_analysis_;

  static void seed(const Vec& x, int start, std::vector<Jet>& xj) {
    const int n = static_cast<int>(x.size());
    for (int i = 0; i < n; ++i) {
      xj[i] = Jet(x[i]);
      if (i >= start && i < start + kChunk) xj[i].v[i - start] = 1.0;
    }
  }
};

}  // namespace ds
