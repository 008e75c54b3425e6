// Shared conformance suite for task plugins: every task plugin must pass it.
//
// To add a task, append its plugin file name to kTaskPlugins below (one line) and add its target
// to the add_dependencies() line of tests/tasks/CMakeLists.txt.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/loader.hpp"
#include "diffusolve/task.hpp"
#include "test_support.hpp"

namespace {

const std::vector<std::string> kTaskPlugins = {
    "libtwo_car.so",
    "libquadrotor.so",
    "libcr3bp.so",
    // The collocation example (examples/cartpole_collocation, n = 5,000), built in-tree into
    // <build>/examples beside the plugin directory.
    "../examples/libcartpole_collocation.so",
};

// Above this many variables the O(n^2)-per-point dense checks run at fewer points.
constexpr int kLargeTask = 1000;

using ds::test::random_point;

// Options under which the finite-difference checks run, per plugin. An adaptive integrator's
// step sequence changes with x, so central differences over 2e-6 also see the jump of the
// integration error (about rtol / 1e-6 in the quotient): cr3bp (solved at rtol 1e-9) is
// checked at rtol 1e-11, where that jump stays below the tolerance. Its derivatives are exact
// for the discrete map at any rtol: tests/tasks/cr3bp_task_test.cpp compares them with the
// generic Jet path at the default setting.
const std::map<std::string, std::vector<std::pair<std::string, std::string>>>
    kDerivativeCheckOptions = {
        {"libcr3bp.so", {{"rtol", "1e-11"}}},
};

bool all_finite(const ds::Vec& v) {
  return v.allFinite();
}

/// Entries of `pattern` row-major, unique and inside rows x cols (and lower-triangle).
void expect_sorted_pattern(const std::vector<std::pair<int, int>>& nz, int rows, int cols,
                           bool lower, const char* what) {
  for (std::size_t i = 0; i < nz.size(); ++i) {
    ASSERT_TRUE(nz[i].first >= 0 && nz[i].first < rows && nz[i].second >= 0 && nz[i].second < cols)
        << what << " entry (" << nz[i].first << ", " << nz[i].second << ") out of range";
    if (lower) {
      ASSERT_GE(nz[i].first, nz[i].second) << what << " entry above the diagonal";
    }
    if (i > 0) {
      ASSERT_LT(nz[i - 1], nz[i]) << what << " entries not unique and row-major";
    }
  }
}

/// Expects `f` to throw ds::InvalidInput whose message contains every string in `needles`.
void expect_invalid(const std::function<void()>& f, const std::vector<std::string>& needles,
                    const std::string& context) {
  try {
    f();
    ADD_FAILURE() << context << ": no ds::InvalidInput thrown";
  } catch (const ds::InvalidInput& e) {
    const std::string msg = e.what();
    for (const std::string& n : needles)
      EXPECT_NE(msg.find(n), std::string::npos)
          << context << ": message \"" << msg << "\" does not mention \"" << n << "\"";
  } catch (const std::exception& e) {
    ADD_FAILURE() << context << ": threw something other than ds::InvalidInput: " << e.what();
  }
}

class TaskConformance : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    ASSERT_NE(std::getenv("DS_PLUGIN_DIR"), nullptr)
        << "DS_PLUGIN_DIR is not set (run through ctest, or export it)";
    task_ = ds::load_task(ds::test::plugin_path(GetParam()));
    ASSERT_NE(task_, nullptr);
  }

  /// A few conditions to evaluate at: protocol ones and freshly sampled ones.
  std::vector<ds::Vec> some_conditions() const {
    std::vector<ds::Vec> ys = task_->test_conditions(2);
    ds::Rng rng(777);
    for (int i = 0; i < 2; ++i) ys.push_back(task_->sample_condition(rng));
    return ys;
  }

  /// Sets the plugin's kDerivativeCheckOptions (for the finite-difference checks).
  void use_derivative_check_options() {
    const auto it = kDerivativeCheckOptions.find(GetParam());
    if (it == kDerivativeCheckOptions.end()) return;
    for (const auto& [name, value] : it->second) task_->set_option(name, value);
  }

  std::shared_ptr<ds::Task> task_;
};

TEST_P(TaskConformance, SpecIsConsistent) {
  const ds::Task& t = *task_;
  const ds::TaskSpec& s = t.spec();
  const int n = s.num_variables, k = s.num_conditions;
  EXPECT_FALSE(s.name.empty());
  EXPECT_FALSE(s.description.empty());
  EXPECT_GT(n, 0);
  EXPECT_GE(k, 0);
  EXPECT_GE(s.num_inequalities, 0);
  EXPECT_GE(s.num_equalities, 0);
  EXPECT_GT(s.num_inequalities + s.num_equalities, 0);
  ASSERT_EQ(s.lower.size(), n);
  ASSERT_EQ(s.upper.size(), n);
  ASSERT_EQ(s.condition_lower.size(), k);
  ASSERT_EQ(s.condition_upper.size(), k);
  EXPECT_TRUE(s.variable_names.empty() || static_cast<int>(s.variable_names.size()) == n);
  EXPECT_TRUE(s.condition_names.empty() || static_cast<int>(s.condition_names.size()) == k);
  for (int i = 0; i < n; ++i) {
    EXPECT_TRUE(std::isfinite(s.lower[i]) && std::isfinite(s.upper[i])) << "variable " << i;
    EXPECT_LT(s.lower[i], s.upper[i]) << "variable " << i;
  }
  for (int i = 0; i < k; ++i) {
    EXPECT_TRUE(std::isfinite(s.condition_lower[i]) && std::isfinite(s.condition_upper[i]))
        << "condition " << i;
    EXPECT_LE(s.condition_lower[i], s.condition_upper[i]) << "condition " << i;
  }
  // A declared control-sequence layout (cvae-lstm) covers x exactly.
  if (s.sequence_steps > 0) {
    EXPECT_GE(s.sequence_offset, 0);
    EXPECT_GT(s.sequence_width, 0);
    EXPECT_EQ(s.sequence_offset + s.sequence_steps * s.sequence_width, n);
    EXPECT_NO_THROW(ds::check_sequence_layout(s));
  }
  // A collection grid, if any, lies in the condition box.
  for (const ds::Vec& y : t.collection_conditions()) EXPECT_NO_THROW(t.check_condition(y));
  std::set<std::string> names(s.variable_names.begin(), s.variable_names.end());
  EXPECT_EQ(names.size(), s.variable_names.size()) << "duplicate variable names";
  EXPECT_GT(s.protocol_conditions, 0);
  EXPECT_EQ(t.name(), s.name);
  EXPECT_EQ(t.num_constraints(), s.num_inequalities + s.num_equalities);
  // Re-setting every option to its default leaves the spec as it was.
  for (const ds::OptionSpec& o : t.options().specs()) {
    const ds::TaskSpec before = t.spec();
    task_->set_option(o.name, o.default_value);
    EXPECT_EQ(t.spec().num_inequalities, before.num_inequalities) << o.name;
    EXPECT_EQ(t.spec().num_equalities, before.num_equalities) << o.name;
    EXPECT_EQ(t.spec().num_variables, before.num_variables) << o.name;
  }
}

TEST_P(TaskConformance, ValuesFiniteAcrossTheBox) {
  const ds::Task& t = *task_;
  ds::Rng rng(11);
  for (const ds::Vec& y : some_conditions()) {
    std::vector<ds::Vec> xs = {t.lower_bounds(), t.upper_bounds(),
                               0.5 * (t.lower_bounds() + t.upper_bounds())};
    for (int i = 0; i < 20; ++i) xs.push_back(random_point(t, rng));
    for (const ds::Vec& x : xs) {
      ds::Vec g, h;
      t.constraints(x, y, g, h);
      ASSERT_EQ(g.size(), t.num_inequalities());
      ASSERT_EQ(h.size(), t.num_equalities());
      EXPECT_TRUE(all_finite(g)) << "g not finite";
      EXPECT_TRUE(all_finite(h)) << "h not finite";
      EXPECT_TRUE(std::isfinite(t.objective(x, y)));
    }
  }
}

TEST_P(TaskConformance, JacobianMatchesFiniteDifferences) {
  use_derivative_check_options();
  const ds::Task& t = *task_;
  const int n = t.num_variables(), mi = t.num_inequalities(), m = t.num_constraints();
  ds::Rng rng(12345);
  std::vector<ds::Vec> ys = some_conditions();
  const bool large = n > kLargeTask;
  if (large) ys.resize(1);
  for (std::size_t yi = 0; yi < ys.size(); ++yi) {
    const ds::Vec& y = ys[yi];
    for (int pi = 0; pi < (large ? 1 : 3); ++pi) {
      const ds::Vec x = random_point(t, rng);
      ds::Vec g, h, g0, h0;
      ds::RowMat jac;
      t.constraint_jacobian(x, y, g, h, jac);
      t.constraints(x, y, g0, h0);
      ASSERT_EQ(jac.rows(), m);
      ASSERT_EQ(jac.cols(), n);
      // constraint_jacobian's values equal constraints()'s.
      for (int r = 0; r < mi; ++r)
        EXPECT_NEAR(g[r], g0[r], 1e-12 * (1 + std::abs(g0[r]))) << "g row " << r;
      for (int r = 0; r < m - mi; ++r)
        EXPECT_NEAR(h[r], h0[r], 1e-12 * (1 + std::abs(h0[r]))) << "h row " << r;
      ds::Vec c0(m);
      c0 << g0, h0;
      int failures = 0;
      const double worst =
          ds::test::jacobian_fd_ratio(t, x, y, jac, c0, [&](int r, int i, double fd) {
            if (++failures <= 5)
              ADD_FAILURE() << "condition " << yi << ", point " << pi << ": d c[" << r << "] / d x["
                            << i << "] = " << jac(r, i) << ", central FD " << fd;
          });
      EXPECT_EQ(failures, 0) << "worst error / tolerance " << worst;
    }
  }
}

TEST_P(TaskConformance, ObjectiveGradientMatchesFiniteDifferences) {
  use_derivative_check_options();
  const ds::Task& t = *task_;
  ds::Rng rng(54321);
  for (const ds::Vec& y : some_conditions()) {
    for (int pi = 0; pi < 3; ++pi) {
      const ds::Vec x = random_point(t, rng);
      ds::Vec grad;
      const double f = t.objective_gradient(x, y, grad);
      ASSERT_EQ(grad.size(), t.num_variables());
      EXPECT_NEAR(f, t.objective(x, y), 1e-12 * (1 + std::abs(f)));
      for (int i = 0; i < x.size(); ++i) {
        const double step = 1e-6 * std::max(1.0, std::abs(x[i]));
        ds::Vec xp = x, xm = x;
        xp[i] += step;
        xm[i] -= step;
        const double fd = (t.objective(xp, y) - t.objective(xm, y)) / (2 * step);
        EXPECT_NEAR(grad[i], fd, 1e-5 * (1 + std::abs(grad[i])) + 1e-13 * (1 + std::abs(f)) / step)
            << "d J / d x[" << i << "]";
      }
    }
  }
}

/// sigma * grad J + jac^T [lambda_g; lambda_h], from first derivatives only (the sparse
/// Jacobian values, O(nnz)).
ds::Vec lagrangian_gradient(const ds::Task& t, const std::vector<std::pair<int, int>>& nz,
                            const ds::Vec& x, const ds::Vec& y, double sigma,
                            const ds::Vec& lambda) {
  ds::Vec grad, g, h, v;
  t.objective_gradient(x, y, grad);
  t.constraint_jacobian_values(x, y, g, h, v);
  ds::Vec out = sigma * grad;
  for (std::size_t k = 0; k < nz.size(); ++k) out[nz[k].second] += v[k] * lambda[nz[k].first];
  return out;
}

TEST_P(TaskConformance, LagrangianHessianMatchesFiniteDifferences) {
  use_derivative_check_options();
  const ds::Task& t = *task_;
  if (!t.has_lagrangian_hessian()) GTEST_SKIP() << "task provides no exact Hessian";
  const int n = t.num_variables(), mi = t.num_inequalities(), m = t.num_constraints();
  const std::vector<std::pair<int, int>> nz = t.hessian_sparsity();
  const std::set<std::pair<int, int>> pattern(nz.begin(), nz.end());
  for (const auto& [r, c] : nz) ASSERT_TRUE(r >= 0 && r < n && c >= 0 && c <= r);
  ds::Rng rng(2718);
  const std::vector<ds::Vec> ys = t.test_conditions(n > kLargeTask ? 1 : 2);
  const std::vector<std::pair<int, int>> jnz = t.jacobian_sparsity();
  for (std::size_t yi = 0; yi < ys.size(); ++yi) {
    const ds::Vec& y = ys[yi];
    const ds::Vec x = random_point(t, rng);
    const double sigma = 0.7;
    ds::Vec lambda(m);
    for (int r = 0; r < m; ++r) lambda[r] = r < mi ? rng.uniform(0, 1) : rng.uniform(-1, 1);
    ds::Mat hess;
    t.lagrangian_hessian(x, y, sigma, lambda.head(mi), lambda.tail(m - mi), hess);
    ASSERT_EQ(hess.rows(), n);
    ASSERT_EQ(hess.cols(), n);
    EXPECT_TRUE(hess.allFinite());
    EXPECT_LE((hess - hess.transpose()).cwiseAbs().maxCoeff(),
              1e-12 * (1 + hess.cwiseAbs().maxCoeff()));
    const ds::Vec gl = lagrangian_gradient(t, jnz, x, y, sigma, lambda);
    int failures = 0;
    for (int i = 0; i < n; ++i) {
      const double step = 1e-6 * std::max(1.0, std::abs(x[i]));
      ds::Vec xp = x, xm = x;
      xp[i] += step;
      xm[i] -= step;
      const ds::Vec fd = (lagrangian_gradient(t, jnz, xp, y, sigma, lambda) -
                          lagrangian_gradient(t, jnz, xm, y, sigma, lambda)) /
                         (2 * step);
      for (int r = 0; r < n; ++r) {
        const double tol = 1e-5 * (1 + std::abs(hess(r, i))) + 1e-13 * (1 + std::abs(gl[r])) / step;
        if (std::abs(hess(r, i) - fd[r]) > tol && ++failures <= 5) {
          ADD_FAILURE() << "condition " << yi << ": H(" << r << ", " << i << ") = " << hess(r, i)
                        << ", FD of the Lagrangian gradient " << fd[r];
        }
        if (r >= i && hess(r, i) != 0.0 && pattern.count({r, i}) == 0 && ++failures <= 5) {
          ADD_FAILURE() << "non-zero Hessian entry (" << r << ", " << i
                        << ") not in hessian_sparsity()";
        }
      }
    }
    EXPECT_EQ(failures, 0);
  }
}

TEST_P(TaskConformance, SparsityCoversEveryNonZero) {
  const ds::Task& t = *task_;
  const int n = t.num_variables(), m = t.num_constraints();
  const std::vector<std::pair<int, int>> nz = t.jacobian_sparsity();
  for (std::size_t i = 0; i < nz.size(); ++i) {
    ASSERT_TRUE(nz[i].first >= 0 && nz[i].first < m && nz[i].second >= 0 && nz[i].second < n)
        << "entry (" << nz[i].first << ", " << nz[i].second << ") out of range";
    if (i > 0) {
      ASSERT_LT(nz[i - 1], nz[i]) << "entries not unique and in row-major order";
    }
  }
  const std::set<std::pair<int, int>> pattern(nz.begin(), nz.end());
  ds::Rng rng(999);
  ds::Rng crng(4242);
  for (int trial = 0; trial < (n > kLargeTask ? 2 : 6); ++trial) {
    const ds::Vec y = t.sample_condition(crng);
    const ds::Vec x = random_point(t, rng);
    ds::Vec g, h;
    ds::RowMat jac;
    t.constraint_jacobian(x, y, g, h, jac);
    int missing = 0;
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < n; ++c)
        if (jac(r, c) != 0.0 && pattern.count({r, c}) == 0 && ++missing <= 5) {
          ADD_FAILURE() << "non-zero Jacobian entry (" << r << ", " << c << ") = " << jac(r, c)
                        << " not in jacobian_sparsity()";
        }
    EXPECT_EQ(missing, 0);
  }
}

// The sparse calls (what Ipopt uses) equal the dense ones: the Jacobian values in the order of
// jacobian_sparsity() (bit for bit: ds::AutoDiffTask's compressed passes do the dense passes'
// arithmetic), the Hessian's lower triangle in the order of hessian_sparsity(), and both patterns
// are sorted, unique, in range; the Hessian's covers every non-zero of the dense Hessian.
TEST_P(TaskConformance, SparseValuesMatchTheDensePath) {
  const ds::Task& t = *task_;
  const int n = t.num_variables(), m = t.num_constraints(), mi = t.num_inequalities();
  const std::vector<std::pair<int, int>> nz = t.jacobian_sparsity();
  expect_sorted_pattern(nz, m, n, false, "jacobian_sparsity()");
  ds::Rng rng(4711);
  const ds::Vec y = t.test_conditions(1).front();
  const ds::Vec x = random_point(t, rng);
  ds::test::expect_sparse_jacobian_equals_dense(t, x, y);
  if (!t.has_lagrangian_hessian()) return;
  int bad = 0;
  ds::Vec v;
  const std::vector<std::pair<int, int>> hz = t.hessian_sparsity();
  expect_sorted_pattern(hz, n, n, true, "hessian_sparsity()");
  ds::Vec lambda(m);
  for (int r = 0; r < m; ++r) lambda[r] = r < mi ? rng.uniform(0, 1) : rng.uniform(-1, 1);
  ds::Mat hess;
  t.lagrangian_hessian_values(x, y, 0.6, lambda.head(mi), lambda.tail(m - mi), v);
  t.lagrangian_hessian(x, y, 0.6, lambda.head(mi), lambda.tail(m - mi), hess);
  ASSERT_EQ(v.size(), static_cast<Eigen::Index>(hz.size()));
  const double scale = 1 + hess.cwiseAbs().maxCoeff();
  double inside = 0.0;
  for (std::size_t k = 0; k < hz.size(); ++k) {
    const double d = hess(hz[k].first, hz[k].second);
    if (std::abs(v[k] - d) > 1e-11 * scale && ++bad <= 5)
      ADD_FAILURE() << "sparse Hessian entry (" << hz[k].first << ", " << hz[k].second
                    << ") = " << v[k] << ", dense " << d;
    inside += std::abs(d) * (hz[k].first == hz[k].second ? 1.0 : 2.0);
  }
  EXPECT_EQ(bad, 0);
  EXPECT_NEAR(hess.cwiseAbs().sum(), inside, 1e-12 * (1 + inside))
      << "the dense Hessian has non-zeros outside hessian_sparsity()";
}

TEST_P(TaskConformance, ConditionsAreDeterministicAndValid) {
  const ds::Task& t = *task_;
  ds::Rng a(2024), b(2024);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(t.sample_condition(a), t.sample_condition(b));

  const std::vector<ds::Vec> t1 = t.test_conditions(), t2 = t.test_conditions();
  ASSERT_EQ(static_cast<int>(t1.size()), t.spec().protocol_conditions);
  ASSERT_EQ(t1.size(), t2.size());
  for (std::size_t i = 0; i < t1.size(); ++i) EXPECT_EQ(t1[i], t2[i]);
  EXPECT_EQ(t.test_conditions(3).size(), 3u);

  std::vector<ds::Vec> ys = t1;
  ds::Rng rng(31337);
  for (int i = 0; i < 200; ++i) ys.push_back(t.sample_condition(rng));
  for (const ds::Vec& y : ys) {
    ASSERT_EQ(y.size(), t.num_conditions());
    EXPECT_NO_THROW(t.check_condition(y));
    for (int i = 0; i < y.size(); ++i) {
      EXPECT_GE(y[i], t.spec().condition_lower[i]);
      EXPECT_LE(y[i], t.spec().condition_upper[i]);
    }
  }
}

TEST_P(TaskConformance, CheckConditionRejectsBadInput) {
  const ds::Task& t = *task_;
  const std::string name = t.name();
  const int k = t.num_conditions();
  ds::Rng rng(5);
  const ds::Vec good = t.sample_condition(rng);
  expect_invalid([&] { t.check_condition(ds::Vec::Zero(k + 1)); }, {name}, "length k + 1");
  expect_invalid([&] { t.check_condition(ds::Vec()); }, {name}, "empty condition");
  for (int i = 0; i < k; ++i) {
    ds::Vec y = good;
    y[i] = std::nan("");
    expect_invalid([&] { t.check_condition(y); }, {name}, "NaN at " + std::to_string(i));
    const double lo = t.spec().condition_lower[i], hi = t.spec().condition_upper[i];
    y = good;
    y[i] = hi + (hi - lo) + 1.0;
    expect_invalid([&] { t.check_condition(y); }, {name}, "above box at " + std::to_string(i));
    y = good;
    y[i] = lo - (hi - lo) - 1.0;
    expect_invalid([&] { t.check_condition(y); }, {name}, "below box at " + std::to_string(i));
  }
}

TEST_P(TaskConformance, RolloutAndDiagnosticsAreConsistent) {
  const ds::Task& t = *task_;
  ds::Rng rng(8);
  for (const ds::Vec& y : some_conditions()) {
    const ds::Vec x = random_point(t, rng);
    const ds::Trajectory tr = t.rollout(x, y);
    if (tr.times.size() > 0 || tr.states.size() > 0) {
      ASSERT_EQ(tr.times.size(), tr.states.rows());
      ASSERT_EQ(static_cast<std::size_t>(tr.states.cols()), tr.state_names.size());
      EXPECT_TRUE(tr.times.allFinite());
      EXPECT_TRUE(tr.states.allFinite());
      for (int i = 1; i < tr.times.size(); ++i) EXPECT_LE(tr.times[i - 1], tr.times[i]);
    }
    for (const auto& [key, value] : t.diagnostics(x, y)) {
      EXPECT_FALSE(key.empty());
      EXPECT_TRUE(std::isfinite(value)) << key;
    }
  }
}

// The declared control-sequence layout is the one the dynamics use. Perturbing one control of
// step s changes the rollout from some row on; all controls of one step act from the step's
// start, so they share that first changed row, and a later step's first changed row is never
// earlier. A wrong layout -- e.g. the interleaved default over controls stored in blocks, where
// "step 0" would be (ax_0, ax_1, ax_2) -- mixes steps and fails the first check.
TEST_P(TaskConformance, SequenceLayoutMatchesTheRollout) {
  const ds::Task& t = *task_;
  const ds::TaskSpec& s = t.spec();
  if (s.sequence_steps == 0) GTEST_SKIP() << "the task declares no control-sequence layout";
  ASSERT_NO_THROW(ds::check_sequence_layout(s));
  ds::Rng rng(21);
  const ds::Vec y = t.test_conditions(1).front();
  const ds::Vec x = random_point(t, rng);
  const ds::Trajectory base = t.rollout(x, y);
  if (base.states.rows() == 0) GTEST_SKIP() << "the task has no rollout";
  // The first rollout row that changes when x[i] moves by 1e-3 of its range (-1: none).
  const auto first_changed = [&](int i) {
    ds::Vec xp = x;
    const double step = 1e-3 * (s.upper[i] - s.lower[i]);
    xp[i] = xp[i] + step <= s.upper[i] ? xp[i] + step : xp[i] - step;
    const ds::Trajectory tr = t.rollout(xp, y);
    const Eigen::Index rows = std::min(tr.states.rows(), base.states.rows());
    for (Eigen::Index r = 0; r < rows; ++r)
      if ((tr.states.row(r) - base.states.row(r)).cwiseAbs().maxCoeff() > 0.0)
        return static_cast<int>(r);
    return tr.states.rows() == base.states.rows() ? -1 : static_cast<int>(rows);
  };
  int previous = -1;
  for (int st = 0; st < s.sequence_steps; ++st) {
    const int first = first_changed(ds::sequence_index(s, st, 0));
    EXPECT_GE(first, 0) << "control 0 of step " << st << " (x[" << ds::sequence_index(s, st, 0)
                        << "]) does not change the rollout";
    for (int j = 1; j < s.sequence_width; ++j)
      EXPECT_EQ(first_changed(ds::sequence_index(s, st, j)), first)
          << "control " << j << " of step " << st << " (x[" << ds::sequence_index(s, st, j)
          << "]) changes the rollout from another row than control 0 (x["
          << ds::sequence_index(s, st, 0) << "]): the declared layout mixes steps";
    EXPECT_GE(first, previous) << "step " << st << " acts earlier than step " << st - 1;
    previous = first;
    if (::testing::Test::HasFailure()) break;
  }
}

std::string param_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string s = info.param.substr(info.param.find_last_of('/') + 1);
  if (s.rfind("lib", 0) == 0) s = s.substr(3);
  if (s.size() > 3 && s.substr(s.size() - 3) == ".so") s = s.substr(0, s.size() - 3);
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

INSTANTIATE_TEST_SUITE_P(Tasks, TaskConformance, ::testing::ValuesIn(kTaskPlugins), param_name);

}  // namespace
