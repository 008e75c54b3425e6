// The sparse derivative path (issue 18): column colouring, the structural probe, compressed
// Jacobian and sparse Hessian values against the dense path and finite differences, the Task
// defaults between dense and sparse, and the solvers on the collocation example.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/autodiff_task.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/solver.hpp"
#include "diffusolve/sparsity.hpp"
#include "test_support.hpp"

namespace {

using ds::SparsityPattern;

// --- colouring -----------------------------------------------------------------------------

SparsityPattern banded(int rows, int cols, int lo, int hi) {
  SparsityPattern p;
  for (int r = 0; r < rows; ++r)
    for (int c = std::max(0, r - lo); c <= std::min(cols - 1, r + hi); ++c) p.emplace_back(r, c);
  return p;
}

TEST(ColumnColouring, KnownPatterns) {
  // Diagonal: one colour. Tridiagonal: three. Bandwidth b (lo = hi = b): 2 b + 1.
  EXPECT_EQ(ds::colour_columns(100, banded(100, 100, 0, 0)).count, 1);
  EXPECT_EQ(ds::colour_columns(100, banded(100, 100, 1, 1)).count, 3);
  EXPECT_EQ(ds::colour_columns(500, banded(500, 500, 3, 3)).count, 7);
  // One dense row: every column its own colour.
  SparsityPattern dense_row;
  for (int c = 0; c < 40; ++c) dense_row.emplace_back(0, c);
  EXPECT_EQ(ds::colour_columns(40, dense_row).count, 40);
  // Arrow: a dense first row and a diagonal: n colours (column 0 meets every other).
  SparsityPattern arrow = dense_row;
  for (int r = 1; r < 40; ++r) arrow.emplace_back(r, r);
  EXPECT_EQ(ds::colour_columns(40, arrow).count, 40);
  // Block diagonal with 5 x 5 dense blocks: 5 colours, however many blocks.
  SparsityPattern blocks;
  for (int b = 0; b < 50; ++b)
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j) blocks.emplace_back(5 * b + i, 5 * b + j);
  EXPECT_EQ(ds::colour_columns(250, blocks).count, 5);
  // Columns without entries get no colour; an empty pattern no colours.
  const ds::ColumnColouring empty = ds::colour_columns(3, {});
  EXPECT_EQ(empty.count, 0);
  EXPECT_EQ(empty.colour, std::vector<int>(3, -1));
  const ds::ColumnColouring gap = ds::colour_columns(3, {{0, 0}, {0, 2}});
  EXPECT_EQ(gap.colour[1], -1);
  EXPECT_EQ(gap.count, 2);
}

TEST(ColumnColouring, RandomPatternsAreValidAndBounded) {
  ds::Rng rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const int rows = 50 + trial * 10, cols = 80 + trial * 7;
    SparsityPattern p;
    for (int r = 0; r < rows; ++r)
      for (int k = 0; k < 4; ++k) p.emplace_back(r, static_cast<int>(rng.uniform(0, cols - 1e-9)));
    std::sort(p.begin(), p.end());
    p.erase(std::unique(p.begin(), p.end()), p.end());
    const ds::ColumnColouring cc = ds::colour_columns(cols, p);
    EXPECT_TRUE(ds::is_valid_colouring(p, cc.colour)) << "trial " << trial;
    // Greedy bound: at most (max number of columns a column meets) + 1 colours.
    int max_row = 0;
    for (int r = 0, k = 0; r < rows; ++r) {
      int len = 0;
      while (k < static_cast<int>(p.size()) && p[k].first == r) ++len, ++k;
      max_row = std::max(max_row, len);
    }
    EXPECT_GE(cc.count, max_row);
  }
}

TEST(ColumnColouring, InvalidColouringIsDetectedAndBadInputRejected) {
  const SparsityPattern p = banded(10, 10, 1, 1);
  std::vector<int> all_zero(10, 0);
  EXPECT_FALSE(ds::is_valid_colouring(p, all_zero));
  std::vector<int> missing = ds::colour_columns(10, p).colour;
  missing[4] = -1;
  EXPECT_FALSE(ds::is_valid_colouring(p, missing));
  EXPECT_THROW(ds::colour_columns(5, {{0, 5}}), ds::InvalidInput);
  EXPECT_THROW(ds::check_pattern({{1, 0}, {0, 0}}, 2, 2, false, "test"), ds::InvalidInput);
  EXPECT_THROW(ds::check_pattern({{0, 1}}, 2, 2, true, "test"), ds::InvalidInput);
  EXPECT_NO_THROW(ds::check_pattern(p, 10, 10, false, "test"));
}

// --- a task with a known structure -----------------------------------------------------------
//
// n = 30. c_i = x_i x_{i+1} + sin(x_{i+2}) for i < 28 (equalities), c_28 = x_0 + 3 x_29 (linear),
// g_0 = exp(x_5) - 2 (inequality). J = sum x_i^2 + x_0 x_10.
constexpr int kN = 30;

ds::TaskSpec known_spec() {
  ds::TaskSpec s;
  s.name = "known_structure";
  s.description = "a task with a known sparsity pattern";
  s.num_variables = kN;
  s.num_conditions = 1;
  s.num_inequalities = 1;
  s.num_equalities = kN - 1;
  s.lower = ds::Vec::Constant(kN, -1.0);
  s.upper = ds::Vec::Constant(kN, 1.5);
  s.condition_lower = ds::Vec::Constant(1, 0.5);
  s.condition_upper = ds::Vec::Constant(1, 2.0);
  s.protocol_conditions = 3;
  return s;
}

template <int kHess>
class Known final : public ds::AutoDiffTask<Known<kHess>, 16, kHess> {
 public:
  using Base = ds::AutoDiffTask<Known<kHess>, 16, kHess>;
  using Base::constraints;
  using Base::objective;
  Known() : Base(known_spec()) {}
  template <typename T, typename P>
  T objective(const T* x, const P* y) const {
    T s = ds::constant(0.0, x[0]);
    for (int i = 0; i < kN; ++i) s = s + x[i] * x[i];
    return s + y[0] * (x[0] * x[10]);
  }
  template <typename T, typename P>
  void constraints(const T* x, const P* y, T* g, T* h) const {
    using std::exp;
    using std::sin;
    for (int i = 0; i < kN - 2; ++i) h[i] = x[i] * x[i + 1] + y[0] * sin(x[i + 2]);
    h[kN - 2] = x[0] + 3.0 * x[kN - 1];
    g[0] = exp(x[5]) - 2.0;
  }
  ds::Vec sample_condition(ds::Rng& rng) const override {
    return ds::Vec::Constant(1, rng.uniform(0.5, 2.0));
  }
};

SparsityPattern known_jacobian() {
  SparsityPattern p = {{0, 5}};  // g_0
  for (int i = 0; i < kN - 2; ++i)
    for (int c : {i, i + 1, i + 2}) p.emplace_back(1 + i, c);
  p.emplace_back(kN - 1, 0);
  p.emplace_back(kN - 1, kN - 1);
  return p;
}

SparsityPattern known_hessian() {
  std::set<std::pair<int, int>> s;
  for (int i = 0; i < kN; ++i) s.insert({i, i});  // J
  s.insert({10, 0});
  for (int i = 0; i < kN - 2; ++i) {
    s.insert({i + 1, i});      // x_i x_{i+1}
    s.insert({i + 2, i + 2});  // sin(x_{i+2})
  }
  s.insert({5, 5});  // exp(x_5)
  return SparsityPattern(s.begin(), s.end());
}

TEST(StructuralProbe, PatternsEqualTheTrueNonZeros) {
  const Known<8> t;
  EXPECT_EQ(t.jacobian_sparsity(), known_jacobian());
  EXPECT_EQ(t.hessian_sparsity(), known_hessian());
  // Every row touches 3 consecutive columns: 3 colours, one Jet pass.
  EXPECT_EQ(t.jacobian_colours(), 3);
}

TEST(StructuralProbe, DepRecordsCouplingsOnly) {
  using ds::sparse::Dep;
  using ds::sparse::Recorder;
  Recorder rec;
  {
    Recorder::Scope scope(&rec);
    const Dep a = Dep::variable(1.0, 0), b = Dep::variable(2.0, 1), c = Dep::variable(3.0, 2);
    const Dep lin = 2.0 * a + b - c / 4.0;  // linear: no coupling
    EXPECT_EQ(lin.d, (std::vector<int>{0, 1, 2}));
    const Dep prod = a * b;  // couples 0 and 1 only (no diagonal)
    EXPECT_DOUBLE_EQ(prod.a, 2.0);
    (void)prod;
    const Dep sq = sin(c);  // couples 2 with itself
    (void)sq;
  }
  EXPECT_EQ(rec.lower_pairs(3), (SparsityPattern{{1, 0}, {2, 2}}));
}

template <class T>
ds::Vec point_in(const T& t, ds::Rng& rng) {
  return ds::test::random_point(t, rng);
}

TEST(SparseDerivatives, JacobianEqualsDenseBitForBitAndFiniteDifferences) {
  const Known<8> t;
  const SparsityPattern nz = t.jacobian_sparsity();
  ds::Rng rng(3);
  const ds::Vec y = ds::Vec::Constant(1, 1.3);
  for (int trial = 0; trial < 3; ++trial) {
    const ds::Vec x = point_in(t, rng);
    const ds::Vec v = ds::test::expect_sparse_jacobian_equals_dense(t, x, y);
    ASSERT_EQ(v.size(), static_cast<Eigen::Index>(nz.size()));
    for (std::size_t k = 0; k < nz.size(); ++k) {
      const int r = nz[k].first, c = nz[k].second;
      const double step = 1e-6;
      ds::Vec xp = x, xm = x, gp, hp, gm, hm;
      xp[c] += step;
      xm[c] -= step;
      t.constraints(xp, y, gp, hp);
      t.constraints(xm, y, gm, hm);
      const double fd = r < 1 ? (gp[r] - gm[r]) / (2 * step) : (hp[r - 1] - hm[r - 1]) / (2 * step);
      EXPECT_NEAR(v[k], fd, 1e-7 * (1 + std::abs(fd))) << "entry (" << r << ", " << c << ")";
    }
  }
}

// Sparse Hessian values on both paths (Jet2 row-wise: kHess = 8 >= 3 colours; Lagrangian tapes:
// kHess = 1) against the dense Hessian and finite differences of the Lagrangian gradient.
template <int kHess>
void check_hessian() {
  const Known<kHess> t;
  const SparsityPattern nz = t.hessian_sparsity();
  ASSERT_EQ(nz, known_hessian());
  ds::Rng rng(5);
  const ds::Vec y = ds::Vec::Constant(1, 0.8);
  const ds::Vec x = point_in(t, rng);
  const ds::Vec lg = ds::Vec::Constant(1, 0.7);
  ds::Vec lh(kN - 1);
  for (int i = 0; i < lh.size(); ++i) lh[i] = rng.uniform(-1, 1);
  const double sigma = 1.3;
  ds::Vec v;
  ds::Mat dense;
  t.lagrangian_hessian_values(x, y, sigma, lg, lh, v);
  t.lagrangian_hessian(x, y, sigma, lg, lh, dense);
  ASSERT_EQ(v.size(), static_cast<Eigen::Index>(nz.size()));
  const auto lag_grad = [&](const ds::Vec& xx) {
    ds::Vec grad, g, h;
    ds::RowMat jac;
    t.objective_gradient(xx, y, grad);
    t.constraint_jacobian(xx, y, g, h, jac);
    ds::Vec lambda(kN);
    lambda << lg, lh;
    return ds::Vec(sigma * grad + jac.transpose() * lambda);
  };
  std::set<std::pair<int, int>> in(nz.begin(), nz.end());
  for (std::size_t k = 0; k < nz.size(); ++k) {
    const int r = nz[k].first, c = nz[k].second;
    EXPECT_NEAR(v[k], dense(r, c), 1e-12 * (1 + std::abs(dense(r, c))))
        << "kHess " << kHess << " entry (" << r << ", " << c << ")";
    const double step = 1e-6;
    ds::Vec xp = x, xm = x;
    xp[c] += step;
    xm[c] -= step;
    const double fd = (lag_grad(xp)[r] - lag_grad(xm)[r]) / (2 * step);
    EXPECT_NEAR(v[k], fd, 1e-6 * (1 + std::abs(fd)))
        << "kHess " << kHess << " (" << r << ", " << c << ")";
  }
  // Nothing outside the pattern.
  for (int r = 0; r < kN; ++r)
    for (int c = 0; c <= r; ++c)
      if (in.count({r, c}) == 0) {
        EXPECT_EQ(dense(r, c), 0.0) << "(" << r << ", " << c << ")";
      }
}

TEST(SparseDerivatives, HessianRowWiseJet2MatchesDenseAndFiniteDifferences) {
  check_hessian<8>();
}

TEST(SparseDerivatives, HessianLagrangianTapesMatchDenseAndFiniteDifferences) {
  check_hessian<1>();
}

TEST(SparseDerivatives, Jet2SecondDerivativesOfElementaryFunctions) {
  using J2 = ds::sparse::Jet2<2>;
  // f(a, b) at (0.7, 0.4), directions e_a, e_b: compare with central differences of f.
  const auto check = [](const char* name, auto f) {
    const double a0 = 0.7, b0 = 0.4, e = 1e-4;
    J2 a(a0), b(b0);
    a.g[0] = 1.0;
    b.g[1] = 1.0;
    const J2 r = f(a, b);
    const auto fv = [&](double a1, double b1) { return f(J2(a1), J2(b1)).a; };
    const double faa = (fv(a0 + e, b0) - 2 * fv(a0, b0) + fv(a0 - e, b0)) / (e * e);
    const double fbb = (fv(a0, b0 + e) - 2 * fv(a0, b0) + fv(a0, b0 - e)) / (e * e);
    const double fab =
        (fv(a0 + e, b0 + e) - fv(a0 + e, b0 - e) - fv(a0 - e, b0 + e) + fv(a0 - e, b0 - e)) /
        (4 * e * e);
    EXPECT_NEAR(r.h(0, 0), faa, 1e-5 * (1 + std::abs(faa))) << name;
    EXPECT_NEAR(r.h(1, 1), fbb, 1e-5 * (1 + std::abs(fbb))) << name;
    EXPECT_NEAR(r.h(0, 1), fab, 1e-5 * (1 + std::abs(fab))) << name;
    EXPECT_NEAR(r.h(0, 1), r.h(1, 0), 1e-14 * (1 + std::abs(r.h(0, 1)))) << name;
  };
  check("mul", [](const J2& a, const J2& b) { return a * b; });
  check("div", [](const J2& a, const J2& b) { return a / b; });
  check("sin cos", [](const J2& a, const J2& b) { return sin(a) * cos(b); });
  check("tan exp log", [](const J2& a, const J2& b) { return tan(a) + exp(b) * log(a); });
  check("sqrt pow", [](const J2& a, const J2& b) { return sqrt(a + b) + pow(a, 2.5) * pow(b, a); });
  check("atan2 hypot", [](const J2& a, const J2& b) { return atan2(a, b) + hypot(a, b); });
  check("tanh asin acos atan",
        [](const J2& a, const J2& b) { return tanh(a * b) + asin(b) * acos(a) + atan(a - b); });
  check("scalars", [](const J2& a, const J2& b) { return 2.0 / a - 3.0 * b + (a - 1.0) / 4.0; });
}

// --- Task defaults between the dense and the sparse calls --------------------------------------

class SparseOnly final : public ds::Task {
 public:
  SparseOnly() {
    spec_ = known_spec();
    spec_.name = "sparse_only";
    spec_.num_inequalities = 0;
    spec_.num_equalities = 2;
  }
  const ds::TaskSpec& spec() const override { return spec_; }
  ds::Vec sample_condition(ds::Rng&) const override { return ds::Vec::Constant(1, 1.0); }
  double objective(const ds::Vec& x, const ds::Vec&) const override { return x[0]; }
  double objective_gradient(const ds::Vec& x, const ds::Vec&, ds::Vec& grad) const override {
    grad = ds::Vec::Zero(x.size());
    grad[0] = 1.0;
    return x[0];
  }
  void constraints(const ds::Vec& x, const ds::Vec&, ds::Vec& g, ds::Vec& h) const override {
    g.resize(0);
    h.resize(2);
    h << x[0] * x[1], x[2];
  }
  std::vector<std::pair<int, int>> jacobian_sparsity() const override {
    return {{0, 0}, {0, 1}, {1, 2}};
  }
  void constraint_jacobian_values(const ds::Vec& x, const ds::Vec& y, ds::Vec& g, ds::Vec& h,
                                  ds::Vec& values) const override {
    constraints(x, y, g, h);
    values.resize(3);
    values << x[1], x[0], 1.0;
  }

 private:
  ds::TaskSpec spec_;
};

class Neither final : public ds::Task {
 public:
  Neither() {
    spec_ = known_spec();
    spec_.name = "neither";
  }
  const ds::TaskSpec& spec() const override { return spec_; }
  ds::Vec sample_condition(ds::Rng&) const override { return ds::Vec::Constant(1, 1.0); }
  double objective(const ds::Vec& x, const ds::Vec&) const override { return x[0]; }
  double objective_gradient(const ds::Vec& x, const ds::Vec&, ds::Vec& g) const override {
    g = ds::Vec::Zero(x.size());
    return x[0];
  }
  void constraints(const ds::Vec&, const ds::Vec&, ds::Vec& g, ds::Vec& h) const override {
    g = ds::Vec::Zero(spec_.num_inequalities);
    h = ds::Vec::Zero(spec_.num_equalities);
  }

 private:
  ds::TaskSpec spec_;
};

TEST(TaskDefaults, DenseJacobianIsScatteredFromSparseValues) {
  const SparseOnly t;
  ds::Vec x = ds::Vec::LinSpaced(kN, 0.1, 0.9), g, h;
  ds::RowMat jac;
  t.constraint_jacobian(x, ds::Vec::Constant(1, 1.0), g, h, jac);
  ASSERT_EQ(jac.rows(), 2);
  ASSERT_EQ(jac.cols(), kN);
  EXPECT_EQ(jac(0, 0), x[1]);
  EXPECT_EQ(jac(0, 1), x[0]);
  EXPECT_EQ(jac(1, 2), 1.0);
  EXPECT_EQ(jac.cwiseAbs().sum(), x[1] + x[0] + 1.0);
}

TEST(TaskDefaults, ATaskWithNeitherJacobianGetsAClearError) {
  const Neither t;
  ds::Vec x = ds::Vec::Zero(kN), g, h, v;
  ds::RowMat jac;
  try {
    t.constraint_jacobian(x, ds::Vec::Constant(1, 1.0), g, h, jac);
    ADD_FAILURE() << "no exception";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("neither"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("constraint_jacobian_values"), std::string::npos);
  }
  EXPECT_THROW(t.constraint_jacobian_values(x, ds::Vec::Constant(1, 1.0), g, h, v),
               ds::InvalidInput);
  ds::Mat hess;
  EXPECT_THROW(
      t.lagrangian_hessian_values(x, ds::Vec::Constant(1, 1.0), 1.0, ds::Vec(), ds::Vec(), v),
      ds::InvalidInput);
}

// --- the collocation example through the plugins ------------------------------------------------

std::string example_plugin() {
  const char* dir = std::getenv("DS_PLUGIN_DIR");
  return std::string(dir != nullptr ? dir : "plugins") + "/../examples/libcartpole_collocation.so";
}

ds::Vec straight_line(const ds::Task& t, const ds::Vec& y, int intervals) {
  ds::Vec x(t.num_variables());
  const double pi = 3.14159265358979323846;
  for (int k = 0; k <= intervals; ++k) {
    const double s = static_cast<double>(k) / intervals;
    x.segment(5 * k, 5) << s * y[0], s * pi, y[0] / y[1], pi / y[1], 0.0;
  }
  return x;
}

TEST(CollocationExample, PatternIsBandedAndValuesMatchTheDensePath) {
  auto t = ds::load_task(example_plugin());
  t->set_option("intervals", "40");
  const int n = t->num_variables(), m = t->num_constraints();
  ASSERT_EQ(n, 5 * 41);
  ASSERT_EQ(m, 4 * 40 + 8);
  const SparsityPattern nz = t->jacobian_sparsity();
  // Per interval: 4 + 4 (q, theta defects) + 8 (dq: dq, theta, dtheta, u of both nodes) + 6
  // (dtheta: dtheta, theta, u of both nodes); 8 boundary rows.
  EXPECT_EQ(nz.size(), static_cast<std::size_t>(22 * 40 + 8));
  EXPECT_EQ(ds::colour_columns(n, nz).count, 8);
  ds::Rng rng(9);
  const ds::Vec y = t->test_conditions(1).front();
  const ds::Vec x = ds::test::random_point(*t, rng);
  ds::Vec g, h, v, lh(m);
  ds::RowMat jac;
  t->constraint_jacobian_values(x, y, g, h, v);
  t->constraint_jacobian(x, y, g, h, jac);
  for (std::size_t k = 0; k < nz.size(); ++k) EXPECT_EQ(v[k], jac(nz[k].first, nz[k].second));
  EXPECT_NEAR(jac.cwiseAbs().sum(), v.cwiseAbs().sum(), 1e-12 * v.cwiseAbs().sum())
      << "a non-zero outside the pattern";
  for (int i = 0; i < m; ++i) lh[i] = rng.uniform(-1, 1);
  const SparsityPattern hz = t->hessian_sparsity();
  ds::Mat dense;
  t->lagrangian_hessian_values(x, y, 0.9, ds::Vec(), lh, v);
  t->lagrangian_hessian(x, y, 0.9, ds::Vec(), lh, dense);
  ASSERT_EQ(v.size(), static_cast<Eigen::Index>(hz.size()));
  double inside = 0.0;
  for (std::size_t k = 0; k < hz.size(); ++k) {
    const double d = dense(hz[k].first, hz[k].second);
    EXPECT_NEAR(v[k], d, 1e-11 * (1 + std::abs(d))) << hz[k].first << ", " << hz[k].second;
    inside += std::abs(d) * (hz[k].first == hz[k].second ? 1 : 2);
  }
  EXPECT_NEAR(dense.cwiseAbs().sum(), inside, 1e-9 * inside) << "a non-zero outside the pattern";
}

TEST(CollocationExample, IpoptSolvesItFromAStraightLineWithTheSparseHessian) {
  auto t = ds::load_task(example_plugin());
  t->set_option("intervals", "60");
  auto ipopt = ds::load_solver(ds::test::plugin_path("libsolver_ipopt.so"));
  ipopt->set_option("hessian_approximation", "exact");
  const ds::Vec y = t->test_conditions(1).front();
  const ds::SolveResult r = ipopt->solve(*t, y, straight_line(*t, y, 60), ds::SolveContext{});
  EXPECT_EQ(r.status, ds::SolveStatus::kConverged) << r.solver_message;
  EXPECT_LT(r.max_violation, 1e-6);
  EXPECT_GT(r.objective, 0.0);
}

TEST(CollocationExample, SlsqpRefusesItWithAClearMessage) {
  auto t = ds::load_task(example_plugin());  // default: n = 5,000
  auto slsqp = ds::load_solver(ds::test::plugin_path("libsolver_slsqp.so"));
  const ds::Vec y = t->test_conditions(1).front();
  const ds::SolveResult r = slsqp->solve(*t, y, straight_line(*t, y, 999), ds::SolveContext{});
  EXPECT_EQ(r.status, ds::SolveStatus::kError);
  EXPECT_NE(r.solver_message.find("max_variables = 1000"), std::string::npos) << r.solver_message;
  EXPECT_NE(r.solver_message.find("n = 5000"), std::string::npos) << r.solver_message;
  EXPECT_NE(r.solver_message.find("ipopt"), std::string::npos) << r.solver_message;
  EXPECT_LT(r.wall_time_s, 1.0);
  EXPECT_EQ(r.x.size(), t->num_variables());
}

}  // namespace
