// The LibTorch companions: each task's own constraint templates on batched float64 tensors equal
// the double instantiation to 1e-10, and autograd's gradient of w . [g; h] equals J^T w from the
// Jet Jacobian. cr3bp is compared on its fixed-step integrator (the companion's path).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>
#include <ostream>
#include <random>
#include <stdexcept>

#include "diffusolve/learn/task_violation.hpp"
#include "diffusolve/learn/torch_loader.hpp"
#include "diffusolve/loader.hpp"
#include "test_support.hpp"

namespace {

struct Case {
  std::string plugin;
  std::vector<std::pair<std::string, std::string>> options;
};

// gtest prints a parameter with PrintTo (else as raw bytes): "libcr3bp.so {integrator=fixed}".
void PrintTo(const Case& c, std::ostream* os) {
  *os << c.plugin << " {";
  for (std::size_t i = 0; i < c.options.size(); ++i)
    *os << (i ? ", " : "") << c.options[i].first << "=" << c.options[i].second;
  *os << "}";
}

class TorchTaskTest : public ::testing::TestWithParam<Case> {};

/// The case's task plugin and its companion, both with the case's options.
std::pair<std::shared_ptr<ds::Task>, std::shared_ptr<ds::TorchTask>> load(const Case& c) {
  const std::string path = ds::test::plugin_path(c.plugin);
  auto task = ds::load_task(path);
  auto tt = ds::load_torch_task(path);
  for (const auto& [k, v] : c.options) {
    task->set_option(k, v);
    tt->task().set_option(k, v);
  }
  return {task, tt};
}

TEST_P(TorchTaskTest, TensorInstantiationMatchesDoubleAndJet) {
  const Case& c = GetParam();
  const auto [task, tt] = load(c);
  const int n = task->num_variables(), k = task->num_conditions();
  const int mi = task->num_inequalities(), me = task->num_equalities(), m = mi + me;
  constexpr int kBatch = 6;
  ds::Rng rng(2024);
  std::vector<ds::Vec> xs, ys;
  for (int b = 0; b < kBatch; ++b) {
    xs.push_back(ds::test::random_point(*task, rng));
    ys.push_back(task->sample_condition(rng));
  }
  const auto f64 = torch::TensorOptions().dtype(torch::kFloat64);
  torch::Tensor x = torch::empty({kBatch, n}, f64), y = torch::empty({kBatch, k}, f64);
  for (int b = 0; b < kBatch; ++b) {
    for (int i = 0; i < n; ++i) x[b][i] = xs[b][i];
    for (int i = 0; i < k; ++i) y[b][i] = ys[b][i];
  }
  x.requires_grad_(true);
  torch::Tensor g, h;
  tt->constraints(x, y, g, h);
  ASSERT_EQ(g.size(1), mi);
  ASSERT_EQ(h.size(1), me);
  torch::Tensor w = torch::randn({kBatch, m}, f64);
  torch::Tensor gh = torch::cat({g, h}, 1);
  (gh * w).sum().backward();
  torch::Tensor grad = x.grad();

  for (int b = 0; b < kBatch; ++b) {
    ds::Vec gd, hd;
    ds::RowMat jac;
    task->constraint_jacobian(xs[b], ys[b], gd, hd, jac);
    double scale = 1.0;
    for (int r = 0; r < mi; ++r) {
      scale = std::max(scale, std::abs(gd[r]));
      EXPECT_NEAR(g[b][r].item<double>(), gd[r], 1e-10 * (1 + std::abs(gd[r])))
          << c.plugin << " sample " << b << " g[" << r << "]";
    }
    for (int r = 0; r < me; ++r)
      EXPECT_NEAR(h[b][r].item<double>(), hd[r], 1e-10 * (1 + std::abs(hd[r])))
          << c.plugin << " sample " << b << " h[" << r << "]";
    ds::Vec wv(m);
    for (int r = 0; r < m; ++r) wv[r] = w[b][r].item<double>();
    const ds::Vec jt_w = jac.transpose() * wv;
    const double tol = 1e-9 * (1.0 + jt_w.cwiseAbs().maxCoeff());
    for (int i = 0; i < n; ++i)
      EXPECT_NEAR(grad[b][i].item<double>(), jt_w[i], tol) << c.plugin << " d/dx" << i;
  }
  // The violation the CDM loss uses: sum relu(g) + sum |h|, the same as core's V.
  torch::Tensor v = tt->violation(x.detach(), y);
  for (int b = 0; b < kBatch; ++b) {
    ds::Vec gd, hd;
    task->constraints(xs[b], ys[b], gd, hd);
    const double vd = gd.cwiseMax(0.0).sum() + hd.cwiseAbs().sum();
    EXPECT_NEAR(v[b].item<double>(), vd, 1e-9 * (1 + vd)) << c.plugin;
  }
}

// cdm's other source of V (violation_source=task): the plugin's own constraints and sparse
// Jacobian give the companion's V and the same gradient of w . V; a row that cannot be evaluated
// (NaN in x) gets V = NaN and passes no gradient to the others once it is left out.
TEST_P(TorchTaskTest, TaskViolationMatchesTheCompanion) {
  const Case& c = GetParam();
  const auto [task, tt] = load(c);
  const int n = task->num_variables(), k = task->num_conditions();
  constexpr int kBatch = 5;
  ds::Rng rng(77);
  const auto f64 = torch::TensorOptions().dtype(torch::kFloat64);
  torch::Tensor x = torch::empty({kBatch, n}, f64), y = torch::empty({kBatch, k}, f64);
  for (int b = 0; b < kBatch; ++b) {
    const ds::Vec xb = ds::test::random_point(*task, rng), yb = task->sample_condition(rng);
    for (int i = 0; i < n; ++i) x[b][i] = xb[i];
    for (int i = 0; i < k; ++i) y[b][i] = yb[i];
  }
  const ds::TaskViolation task_v(*task);
  torch::set_num_threads(2);  // the rows are shared out over two threads, as in training
  torch::Tensor w = torch::rand({kBatch}, f64) + 0.5;
  torch::Tensor xa = x.clone().requires_grad_(true), xb = x.clone().requires_grad_(true);
  torch::Tensor va = tt->violation(xa, y), vb = task_v(xb, y);
  (w * va).sum().backward();
  (w * vb).sum().backward();
  for (int b = 0; b < kBatch; ++b) {
    const double ref = va[b].item<double>();
    EXPECT_NEAR(vb[b].item<double>(), ref, 1e-9 * (1 + ref)) << c.plugin << " row " << b;
    const double scale = 1 + xa.grad()[b].abs().max().item<double>();
    for (int i = 0; i < n; ++i)
      EXPECT_NEAR(xb.grad()[b][i].item<double>(), xa.grad()[b][i].item<double>(), 1e-8 * scale)
          << c.plugin << " row " << b << " d/dx" << i;
  }
  // Row 1 cannot be evaluated: NaN, and the others' V and gradients are unchanged.
  torch::Tensor xc = x.clone();
  xc[1][0] = std::numeric_limits<double>::quiet_NaN();
  xc.requires_grad_(true);
  torch::Tensor vc = task_v(xc, y);
  EXPECT_TRUE(std::isnan(vc[1].item<double>()));
  torch::Tensor ok = torch::isfinite(vc.detach()).nonzero().squeeze(1);
  ASSERT_EQ(ok.size(0), kBatch - 1);
  (w.index_select(0, ok) * vc.index_select(0, ok)).sum().backward();
  EXPECT_EQ(xc.grad()[1].abs().sum().item<double>(), 0.0);
  for (int b : {0, 2, 3, 4})
    EXPECT_TRUE(torch::allclose(xc.grad()[b], xb.grad()[b])) << c.plugin << " row " << b;
  // One thread gives the same V and gradient, bit for bit (each row is computed once, alone).
  torch::set_num_threads(1);
  torch::Tensor x1 = x.clone().requires_grad_(true);
  torch::Tensor v1 = task_v(x1, y);
  (w * v1).sum().backward();
  EXPECT_TRUE(torch::equal(v1.detach(), vb.detach())) << c.plugin;
  EXPECT_TRUE(torch::equal(x1.grad(), xb.grad())) << c.plugin;
  // Wrong shapes or dtype are refused by name.
  EXPECT_THROW(task_v(x.to(torch::kFloat32), y), std::invalid_argument);
  EXPECT_THROW(task_v(x.slice(1, 0, n - 1), y), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(
    Tasks, TorchTaskTest,
    ::testing::Values(Case{"libtwo_car.so", {}}, Case{"libquadrotor.so", {}},
                      Case{"libcr3bp.so", {{"integrator", "fixed"}, {"fixed_steps", "12"}}},
                      // tensor_constraints (whole-batch views), issue 18
                      Case{"../examples/libcartpole_collocation.so", {{"intervals", "30"}}}),
    [](const auto& p) {
      const std::string& path = p.param.plugin;
      const std::string file = path.substr(path.find_last_of('/') + 1);
      return file.substr(3, file.size() - 6);
    });

TEST(TorchTask, ACompanionFromAnotherBuildIsRefusedByItsGuard) {
  try {
    ds::load_torch_task(ds::test::test_plugin_path("libother_torch.so"));
    FAIL() << "no error";
  } catch (const ds::PluginError& e) {
    EXPECT_EQ(e.code(), ds::PluginErrorCode::kAbiMismatch) << e.what();
    EXPECT_NE(std::string(e.what()).find("torch 0.1.0 (this diffusolve: "), std::string::npos)
        << e.what();
  }
}

TEST(TorchTask, MissingCompanionNamesTheFixAndFile) {
  try {
    ds::load_torch_task("/nonexistent/libfoo.so");
    FAIL() << "no error";
  } catch (const ds::PluginError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/libfoo.torch.so"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("TORCH"), std::string::npos);
  }
}

TEST(ViolationRows, ProbabilitiesSumToTheExpectedRowsAndFollowTheWeights) {
  // The header's example: c = 1 / 0.61 once the largest weight is capped at 1.
  const auto p = ds::violation_row_probabilities({1.0, 0.5, 0.1, 0.01}, 2.0);
  ASSERT_EQ(p.size(), 4u);
  EXPECT_DOUBLE_EQ(p[0], 1.0);
  EXPECT_NEAR(p[1], 0.5 / 0.61, 1e-12);
  EXPECT_NEAR(p[2], 0.1 / 0.61, 1e-12);
  EXPECT_NEAR(p[3], 0.01 / 0.61, 1e-12);
  // inverse_k weights of 230 rows at random noise levels in 1..500, 15% of the rows expected.
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> level(1, 500);
  std::vector<double> w(230);
  for (double& x : w) x = 1.0 / level(rng);
  w[3] = 0.0;  // a weight of 0 (low_noise's high levels) is never computed
  const auto q = ds::violation_row_probabilities(w, 0.15 * 230);
  EXPECT_NEAR(std::accumulate(q.begin(), q.end(), 0.0), 0.15 * 230, 1e-9);
  EXPECT_EQ(q[3], 0.0);
  for (std::size_t i = 0; i < w.size(); ++i) {
    EXPECT_GE(q[i], 0.0);
    EXPECT_LE(q[i], 1.0);
    for (std::size_t j = 0; j < w.size(); ++j) {
      if (w[i] > w[j]) {
        EXPECT_GE(q[i], q[j]) << i << " " << j;
      }
    }
  }
  // The largest weight (level 1 or the lowest drawn) is always computed.
  EXPECT_EQ(q[std::max_element(w.begin(), w.end()) - w.begin()], 1.0);
  // More rows expected than have a weight: every weighted row, once.
  const auto all = ds::violation_row_probabilities({0.0, 2.0, 1e-9}, 5.0);
  EXPECT_EQ(all, (std::vector<double>{0.0, 1.0, 1.0}));
  EXPECT_EQ(ds::violation_row_probabilities({0.0, 0.0}, 1.0), (std::vector<double>{0.0, 0.0}));
  EXPECT_THROW(ds::violation_row_probabilities({1.0, -0.1}, 1.0), std::invalid_argument);
  EXPECT_THROW(ds::violation_row_probabilities({1.0, NAN}, 1.0), std::invalid_argument);
  EXPECT_THROW(ds::violation_row_probabilities({1.0}, 0.0), std::invalid_argument);
}

TEST(ViolationRows, APoissonSampleWeightedByOneOverPIsUnbiased) {
  // sum over drawn rows of w_i V_i / p_i has the mean sum w_i V_i: the subsampled L_vio is an
  // estimate of the full one, not a different loss.
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> level(1, 500);
  std::lognormal_distribution<double> v_of(0.0, 1.0);
  const int rows = 230;
  std::vector<double> w(rows), v(rows);
  double exact = 0;
  for (int i = 0; i < rows; ++i) {
    w[i] = 1.0 / level(rng);
    v[i] = v_of(rng) * (1 + 1.0 / w[i] / 100);  // V grows with the noise level
    exact += w[i] * v[i];
  }
  const auto p = ds::violation_row_probabilities(w, 0.15 * rows);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int draws = 20000;
  double mean = 0, mean_sq = 0, computed = 0;
  for (int d = 0; d < draws; ++d) {
    double est = 0;
    for (int i = 0; i < rows; ++i)
      if (u(rng) < p[i]) {
        est += w[i] * v[i] / p[i];
        ++computed;
      }
    mean += est / draws;
    mean_sq += est * est / draws;
  }
  const double se = std::sqrt((mean_sq - mean * mean) / draws);
  EXPECT_NEAR(mean, exact, 4 * se) << "exact " << exact << ", standard error " << se;
  EXPECT_NEAR(computed / draws, 0.15 * rows, 0.5);
}

}  // namespace
