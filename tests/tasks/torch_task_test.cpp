// The LibTorch companions: each task's own constraint templates on batched float64 tensors equal
// the double instantiation to 1e-10, and autograd's gradient of w . [g; h] equals J^T w from the
// Jet Jacobian. cr3bp is compared on its fixed-step integrator (the companion's path).
#include <gtest/gtest.h>

#include <ostream>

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

TEST_P(TorchTaskTest, TensorInstantiationMatchesDoubleAndJet) {
  const Case& c = GetParam();
  const std::string path = ds::test::plugin_path(c.plugin);
  auto task = ds::load_task(path);
  auto tt = ds::load_torch_task(path);
  for (const auto& [k, v] : c.options) {
    task->set_option(k, v);
    tt->task().set_option(k, v);
  }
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

TEST(TorchTask, MissingCompanionNamesTheFixAndFile) {
  try {
    ds::load_torch_task("/nonexistent/libfoo.so");
    FAIL() << "no error";
  } catch (const ds::PluginError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/libfoo.torch.so"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("TORCH"), std::string::npos);
  }
}

}  // namespace
