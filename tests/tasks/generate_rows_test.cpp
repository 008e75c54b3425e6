// Generator::generate_many / generate_rows: the asked rows of generate(), computed alone where the
// generator can (dm, cdm, mixtures of them), for several conditions in one batch, as
// `dsrun collect --shard` asks for them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "diffusolve/experiment/mixture.hpp"
#include "diffusolve/loader.hpp"
#include "diffusolve/projection.hpp"
#include "diffusolve/rng.hpp"
#include "diffusolve/verify.hpp"
#include "test_support.hpp"

namespace {

const std::vector<int> kRows = {45, 3, 17, 60};  // unsorted on purpose: the asked order is kept

ds::Vec two_car_condition() {
  return (ds::Vec(6) << 3, 5, 7, 5, 1, 1).finished();
}
ds::Vec other_condition() {
  return (ds::Vec(6) << 2, 6, 6, 4, 1, 2).finished();
}

std::string shipped_model(const std::string& file) {
  const char* src = std::getenv("DS_SOURCE_DIR");
  return std::string(src != nullptr ? src : ".") + "/data/two_car/" + file;
}

void expect_rows_of(const ds::Mat& rows, const ds::Mat& all, double tol) {
  ASSERT_EQ(rows.rows(), static_cast<Eigen::Index>(kRows.size()));
  ASSERT_EQ(rows.cols(), all.cols());
  for (std::size_t i = 0; i < kRows.size(); ++i)
    EXPECT_LE((rows.row(static_cast<Eigen::Index>(i)) - all.row(kRows[i])).cwiseAbs().maxCoeff(),
              tol)
        << "asked row " << kRows[i];
}

TEST(GenerateRows, DefaultKeepsTheAskedRowsExactly) {
  auto task = ds::load_task(ds::test::plugin_path("libtwo_car.so"));
  auto gen = ds::load_generator(ds::test::plugin_path("libgenerator_uniform.so"));
  gen->prepare(*task);
  const ds::Mat all = gen->generate(*task, two_car_condition(), 64, 7);
  expect_rows_of(gen->generate_rows(*task, two_car_condition(), 64, 7, kRows), all, 0.0);
  EXPECT_EQ(gen->generate_rows(*task, two_car_condition(), 64, 7, {}).rows(), 0);
  EXPECT_THROW(gen->generate_rows(*task, two_car_condition(), 64, 7, {64}), ds::InvalidInput);
}

// The shipped two_car dm or cdm (the parameter), on one LibTorch thread.
class DiffusionRows : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    task = ds::load_task(ds::test::plugin_path("libtwo_car.so"));
    gen = ds::load_generator(ds::test::plugin_path("libgenerator_" + GetParam() + ".so"));
    gen->set_option("model", shipped_model(GetParam() + ".h5"));
    gen->set_option("threads", "1");
    gen->prepare(*task);
    span = (task->upper_bounds() - task->lower_bounds()).maxCoeff();
  }
  std::shared_ptr<ds::Task> task;
  std::shared_ptr<ds::Generator> gen;
  double span = 0.0;
};

// The noise of every row is drawn as for all 64, so a row does not depend on which are asked;
// only the batch's float32 rounding differs.
TEST_P(DiffusionRows, EqualTheRowsOfTheFullBatch) {
  // (sampler, DDIM's eta): stochastic DDIM draws noise at every step, as DDPM does
  const std::vector<std::pair<std::string, std::string>> samplers = {
      {"ddim", "0"}, {"ddim", "1"}, {"ddpm", "0"}};
  for (const auto& [sampler, eta] : samplers) {
    SCOPED_TRACE(sampler + " eta " + eta);
    gen->set_option("sampler", sampler);
    gen->set_option("eta", eta);
    const ds::Mat all = gen->generate(*task, two_car_condition(), 64, 11);
    expect_rows_of(gen->generate_rows(*task, two_car_condition(), 64, 11, kRows), all, 1e-4 * span);
    // Two conditions in one batch: each request's rows are its own condition's and seed's.
    const ds::Mat all2 = gen->generate(*task, other_condition(), 32, 99);
    const std::vector<ds::Mat> both = gen->generate_many(
        *task, {{two_car_condition(), 64, 11, kRows}, {other_condition(), 32, 99, {31, 0}}});
    ASSERT_EQ(both.size(), 2u);
    expect_rows_of(both[0], all, 1e-4 * span);
    ASSERT_EQ(both[1].rows(), 2);
    EXPECT_LE((both[1].row(0) - all2.row(31)).cwiseAbs().maxCoeff(), 1e-4 * span);
    EXPECT_LE((both[1].row(1) - all2.row(0)).cwiseAbs().maxCoeff(), 1e-4 * span);
    // Other seeds give other rows: the checks above are not vacuous.
    const ds::Mat other = gen->generate_rows(*task, two_car_condition(), 64, 12, kRows);
    EXPECT_GT((other.row(0) - all.row(kRows[0])).cwiseAbs().maxCoeff(), 1e-2 * span);
  }
  EXPECT_THROW(gen->generate_rows(*task, two_car_condition(), 64, 11, {-1}), ds::InvalidInput);
}

// DDIM with eta = 1 on all K steps is DDPM: the same posterior mean and variance at every step,
// the same noise draws in the same order. With eta between 0 and 1, or fewer steps, it is neither.
TEST_P(DiffusionRows, DdimWithEtaOneOnEveryStepIsDdpm) {
  gen->set_option("sampler", "ddpm");
  const ds::Mat ddpm = gen->generate(*task, two_car_condition(), 16, 3);
  gen->set_option("sampler", "ddim");
  gen->set_option("steps", "100000");  // every step of the model's K
  gen->set_option("eta", "1");
  const ds::Mat all_steps = gen->generate(*task, two_car_condition(), 16, 3);
  EXPECT_LE((all_steps - ddpm).cwiseAbs().maxCoeff(), 1e-3 * span);
  gen->set_option("eta", "0.5");
  const ds::Mat half = gen->generate(*task, two_car_condition(), 16, 3);
  EXPECT_GT((half - ddpm).cwiseAbs().maxCoeff(), 1e-2 * span);
  gen->set_option("eta", "1");
  gen->set_option("steps", "50");
  const ds::Mat strided = gen->generate(*task, two_car_condition(), 16, 3);
  EXPECT_GT((strided - ddpm).cwiseAbs().maxCoeff(), 1e-2 * span);
  EXPECT_THROW(gen->set_option("eta", "1.5"), ds::InvalidInput);
}

// start=nearest (SDEdit): the bank's nearest-condition solutions, noised to start_level of the
// K steps and denoised from there. At the lowest level the guesses are those solutions, as the
// generator nearest hands them over (the same rows in the same order for the same seed); at
// level 1 the start is forgotten; the asked rows are still the full batch's rows.
TEST_P(DiffusionRows, NearestStartDenoisesTheNearestConditionsSolutions) {
  const std::string bank = shipped_model("train.h5");
  auto nearest = ds::load_generator(ds::test::plugin_path("libgenerator_nearest.so"));
  nearest->set_option("data", bank);
  nearest->prepare(*task);
  const ds::Mat nb = nearest->generate(*task, two_car_condition(), 64, 11);
  const auto mean_dist = [&](const ds::Mat& a) { return (a - nb).rowwise().norm().mean() / span; };
  const ds::Mat from_noise = gen->generate(*task, two_car_condition(), 64, 11);
  gen->set_option("start", "nearest");
  gen->set_option("start_data", bank);
  gen->prepare(*task);
  gen->set_option("start_level", "1e-6");  // one step at the lowest noise level
  const ds::Mat low = gen->generate(*task, two_car_condition(), 64, 11);
  gen->set_option("start_level", "0.3");
  const ds::Mat mid = gen->generate(*task, two_car_condition(), 64, 11);
  expect_rows_of(gen->generate_rows(*task, two_car_condition(), 64, 11, kRows), mid, 1e-4 * span);
  gen->set_option("start_level", "1");
  const ds::Mat high = gen->generate(*task, two_car_condition(), 64, 11);
  EXPECT_LT(mean_dist(low), 0.02) << "the lowest level keeps the neighbours' solutions";
  EXPECT_LT(mean_dist(low), mean_dist(mid));
  EXPECT_LT(mean_dist(mid), mean_dist(high));
  EXPECT_GT(mean_dist(high), 0.5 * mean_dist(from_noise)) << "level 1 forgets the start";
  EXPECT_NE(gen->provenance().find("start nearest"), std::string::npos) << gen->provenance();
  // A bank that is not there is refused at prepare(), naming the file.
  gen->set_option("start_data", "/nonexistent/bank.h5");
  try {
    gen->prepare(*task);
    ADD_FAILURE() << "prepare() accepted a missing bank";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/bank.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("start_data"), std::string::npos) << e.what();
  }
}

// candidates = C: each guess is the least violating of C samples, the first of them the guess of
// candidates = 1 (same seed, up to the batch's float32 rounding), so no row gets worse; the asked
// rows are still the full batch's.
TEST_P(DiffusionRows, CandidatesKeepTheLeastViolatingSampleOfEachGuess) {
  const auto v_of = [&](const ds::Mat& m) {
    std::vector<double> v;
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      v.push_back(ds::verify(*task, two_car_condition(), m.row(r).transpose()).violation);
    return v;
  };
  gen->set_option("steps", "10");
  const std::vector<double> one = v_of(gen->generate(*task, two_car_condition(), 64, 11));
  gen->set_option("candidates", "4");
  const ds::Mat all = gen->generate(*task, two_car_condition(), 64, 11);
  const std::vector<double> four = v_of(all);
  double sum1 = 0, sum4 = 0;
  for (std::size_t r = 0; r < one.size(); ++r) {
    EXPECT_LE(four[r], one[r] * (1 + 1e-4) + 1e-6) << "row " << r;  // float32 batch rounding
    sum1 += one[r];
    sum4 += four[r];
  }
  EXPECT_LT(sum4, 0.9 * sum1) << "four candidates lower the mean V";
  expect_rows_of(gen->generate_rows(*task, two_car_condition(), 64, 11, kRows), all, 1e-4 * span);
  EXPECT_THROW(gen->set_option("candidates", "0"), ds::InvalidInput);
}

// project = P: each guess is moved towards feasibility, so the mean raw V drops (the rows stay
// those of the full batch, each projected alone).
TEST_P(DiffusionRows, ProjectionLowersTheRawViolation) {
  const auto mean_v = [&](const ds::Mat& m) {
    double sum = 0;
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      sum += ds::verify(*task, two_car_condition(), m.row(r).transpose()).violation;
    return sum / static_cast<double>(m.rows());
  };
  gen->set_option("steps", "10");
  const double raw = mean_v(gen->generate(*task, two_car_condition(), 64, 11));
  gen->set_option("project", "3");
  const ds::Mat all = gen->generate(*task, two_car_condition(), 64, 11);
  EXPECT_LT(mean_v(all), 0.7 * raw) << "raw mean V " << raw;
  expect_rows_of(gen->generate_rows(*task, two_car_condition(), 64, 11, kRows), all, 1e-4 * span);
  EXPECT_THROW(gen->set_option("project", "-1"), ds::InvalidInput);
}

INSTANTIATE_TEST_SUITE_P(Shipped, DiffusionRows, ::testing::Values("dm", "cdm"));

// The projection alone: a verified optimum perturbed by 2% of the range violates its
// constraints; a few Gauss-Newton steps take most of that away, never raise V, keep the box;
// zero steps change nothing.
TEST(Projection, GaussNewtonStepsTowardsFeasibility) {
  auto task = ds::load_task(ds::test::plugin_path("libtwo_car.so"));
  auto nearest = ds::load_generator(ds::test::plugin_path("libgenerator_nearest.so"));
  nearest->set_option("data", shipped_model("train.h5"));
  nearest->prepare(*task);
  const ds::Vec y = other_condition();
  const ds::Mat nb = nearest->generate(*task, y, 8, 3);
  const ds::Vec lo = task->lower_bounds(), hi = task->upper_bounds();
  ds::Rng rng(5);
  int improved = 0;
  std::string seen;
  for (Eigen::Index r = 0; r < nb.rows(); ++r) {
    ds::Vec x = nb.row(r).transpose();
    for (Eigen::Index i = 0; i < x.size(); ++i) x[i] += 0.02 * (hi[i] - lo[i]) * rng.normal();
    ds::Vec same = x;
    const ds::ProjectionResult none = ds::project_towards_feasibility(*task, y, same, 0);
    EXPECT_EQ(none.steps, 0);
    EXPECT_EQ(none.violation_before, none.violation_after);
    EXPECT_EQ((same - x.cwiseMax(lo).cwiseMin(hi)).cwiseAbs().maxCoeff(), 0.0);
    const double before = ds::verify(*task, y, x.cwiseMax(lo).cwiseMin(hi)).violation;
    const ds::ProjectionResult p = ds::project_towards_feasibility(*task, y, x, 5);
    EXPECT_NEAR(p.violation_before, before, 1e-9 * (1 + before));
    EXPECT_NEAR(p.violation_after, ds::verify(*task, y, x).violation, 1e-9 * (1 + before));
    EXPECT_LE(p.violation_after, p.violation_before);
    EXPECT_TRUE((x.array() >= lo.array()).all() && (x.array() <= hi.array()).all());
    if (p.violation_after < 0.2 * p.violation_before) ++improved;
    seen += " " + std::to_string(p.violation_before) + " -> " + std::to_string(p.violation_after) +
            " (" + std::to_string(p.steps) + " steps);";
  }
  EXPECT_GE(improved, 5) << "of 8 perturbed optima:" << seen;
  // nearest's option: the neighbours' optima moved towards feasibility at y.
  const auto mean_v = [&](const ds::Mat& m) {
    double sum = 0;
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      sum += ds::verify(*task, y, m.row(r).transpose()).violation;
    return sum / static_cast<double>(m.rows());
  };
  nearest->set_option("project", "3");
  const ds::Mat projected = nearest->generate(*task, y, 8, 3);
  EXPECT_LT(mean_v(projected), 0.7 * mean_v(nb)) << "plain " << mean_v(nb);
}

TEST(GenerateRows, MixtureAsksEachComponentForItsOwnRows) {
  auto task = ds::load_task(ds::test::plugin_path("libtwo_car.so"));
  ds::MixtureGenerator mix("uniform:0.3,dm:0.7");  // rows 0-18 uniform, 19-63 dm
  mix.set_option("dm.model", shipped_model("dm.h5"));
  mix.set_option("dm.threads", "1");
  mix.prepare(*task);
  const double span = (task->upper_bounds() - task->lower_bounds()).maxCoeff();
  const ds::Mat all = mix.generate(*task, two_car_condition(), 64, 5);
  const ds::Mat all2 = mix.generate(*task, other_condition(), 10, 6);  // rows 0-2 uniform
  const std::vector<ds::Mat> got = mix.generate_many(
      *task, {{two_car_condition(), 64, 5, kRows}, {other_condition(), 10, 6, {9, 2}}});
  ASSERT_EQ(got.size(), 2u);
  expect_rows_of(got[0], all, 1e-4 * span);
  EXPECT_EQ(got[0].row(1), all.row(3));  // the uniform row: exact
  EXPECT_LE((got[1].row(0) - all2.row(9)).cwiseAbs().maxCoeff(), 1e-4 * span);
  EXPECT_EQ(got[1].row(1), all2.row(2));
  EXPECT_THROW(mix.generate_rows(*task, two_car_condition(), 64, 5, {70}), ds::InvalidInput);
}

}  // namespace
