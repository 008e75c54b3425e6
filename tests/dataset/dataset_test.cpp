// ds_dataset: HDF5 round trips (float64 exact, float32 to float precision), and every kind of bad
// file refused with a message naming the file and the problem.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include "diffusolve/dataset.hpp"
#include "diffusolve/rng.hpp"

namespace {

namespace fs = std::filesystem;

class DatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ds_dataset_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& f) const { return (dir_ / f).string(); }
  fs::path dir_;
};

ds::Dataset sample_dataset(int n = 5, int k = 2, int conditions = 3, int guesses = 4) {
  ds::Dataset d;
  ds::DatasetInfo& i = d.info;
  i.task = "toy";
  i.num_variables = n;
  i.num_conditions = k;
  i.lower = ds::Vec::Constant(n, -2.0);
  i.upper = ds::Vec::Constant(n, 3.0);
  i.condition_lower = ds::Vec::Zero(k);
  i.condition_upper = ds::Vec::Ones(k);
  i.seed = 42;
  i.guesses_per_condition = guesses;
  i.solver = "ipopt";
  i.generator = "uniform";
  i.solver_options = R"({"tol":"1e-8"})";
  i.collection_key = "abc123";
  i.command = "dsrun collect --task toy";
  ds::Rng rng(7);
  for (int c = 0; c < conditions; ++c) {
    ds::Vec y(k);
    for (int q = 0; q < k; ++q) y[q] = rng.uniform(0, 1);
    d.conditions.push_back(y);
    for (int g = 0; g < guesses; ++g) {
      ds::Attempt a;
      a.job = static_cast<std::uint64_t>(c * guesses + g);
      a.condition = c;
      a.guess = g;
      a.guess_seed = 1000 + static_cast<std::uint64_t>(c);
      a.objective = rng.uniform(-1, 1);
      a.max_violation = g == 1 ? 0.5 : 1e-9;
      a.status = static_cast<std::int8_t>(g == 1 ? ds::SolveStatus::kInfeasible
                                                 : ds::SolveStatus::kConverged);
      a.iterations = 10 + g;
      a.time_s = 0.01 * g;
      a.verified = g != 1;
      a.x.resize(n);
      for (int q = 0; q < n; ++q) a.x[q] = rng.uniform(-2, 3);
      d.attempts.push_back(a);
    }
  }
  return d;
}

void expect_error(const std::function<void()>& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const ds::InvalidInput& e) {
    for (const auto& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "message '" << e.what() << "' lacks '" << p << "'";
  }
}

TEST_F(DatasetTest, RoundTripFloat64IsExact) {
  const ds::Dataset d = sample_dataset();
  ds::write_dataset(path("d.h5"), d);
  const ds::Dataset r = ds::read_dataset(path("d.h5"), "toy");
  EXPECT_EQ(r.info.task, "toy");
  EXPECT_EQ(r.info.seed, 42u);
  EXPECT_EQ(r.info.solver_options, d.info.solver_options);
  EXPECT_EQ(r.info.collection_key, "abc123");
  ASSERT_EQ(r.conditions.size(), d.conditions.size());
  ASSERT_EQ(r.attempts.size(), d.attempts.size());
  EXPECT_EQ(r.verified_count(), 9u);
  for (std::size_t a = 0; a < d.attempts.size(); ++a) {
    const auto &p = d.attempts[a], &q = r.attempts[a];
    EXPECT_EQ(p.job, q.job);
    EXPECT_EQ(p.condition, q.condition);
    EXPECT_EQ(p.guess_seed, q.guess_seed);
    EXPECT_EQ(p.status, q.status);
    EXPECT_EQ(p.verified, q.verified);
    EXPECT_EQ(p.objective, q.objective);
    EXPECT_EQ((p.x - q.x).cwiseAbs().maxCoeff(), 0.0);
  }
  EXPECT_EQ(r.conditions[2], d.conditions[2]);
  EXPECT_EQ(ds::read_dataset_info(path("d.h5")).num_variables, 5);
}

TEST_F(DatasetTest, Float32StorageKeepsFloatPrecisionAndIsSmaller) {
  ds::Dataset d = sample_dataset(60, 2, 20, 50);
  ds::write_dataset(path("d64.h5"), d, {.float32 = false, .compression = 0});
  ds::write_dataset(path("d32.h5"), d, {.float32 = true, .compression = 0});
  const ds::Dataset r = ds::read_dataset(path("d32.h5"));
  for (std::size_t a = 0; a < d.attempts.size(); ++a)
    EXPECT_LE((d.attempts[a].x - r.attempts[a].x).cwiseAbs().maxCoeff(), 3e-7 * 3.0);
  EXPECT_LT(fs::file_size(path("d32.h5")), fs::file_size(path("d64.h5")));
}

TEST_F(DatasetTest, EmptyDatasetRoundTrips) {
  ds::Dataset d = sample_dataset(4, 1, 2, 0);
  ds::write_dataset(path("e.h5"), d);
  const ds::Dataset r = ds::read_dataset(path("e.h5"));
  EXPECT_EQ(r.attempts.size(), 0u);
  EXPECT_EQ(r.conditions.size(), 2u);
}

TEST_F(DatasetTest, MissingFileIsNamed) {
  expect_error([&] { ds::read_dataset(path("nope.h5")); }, {"nope.h5", "cannot read"});
}

TEST_F(DatasetTest, NotHdf5IsRefused) {
  std::ofstream(path("text.h5")) << "hello, this is not HDF5\n";
  expect_error([&] { ds::read_dataset(path("text.h5")); }, {"text.h5", "not an HDF5 file"});
}

TEST_F(DatasetTest, TruncatedFileIsRefused) {
  ds::write_dataset(path("d.h5"), sample_dataset(50, 2, 10, 20));
  const auto size = fs::file_size(path("d.h5"));
  for (double frac : {0.1, 0.5, 0.9, 0.99}) {
    fs::copy_file(path("d.h5"), path("t.h5"), fs::copy_options::overwrite_existing);
    fs::resize_file(path("t.h5"), static_cast<std::uintmax_t>(frac * static_cast<double>(size)));
    expect_error([&] { ds::read_dataset(path("t.h5")); }, {"t.h5"});
  }
}

TEST_F(DatasetTest, CorruptBytesNeverCrash) {
  ds::write_dataset(path("d.h5"), sample_dataset(20, 2, 5, 10),
                    {.float32 = false, .compression = 0});
  const auto size = fs::file_size(path("d.h5"));
  ds::Rng rng(3);
  int refused = 0;
  for (int trial = 0; trial < 40; ++trial) {
    fs::copy_file(path("d.h5"), path("c.h5"), fs::copy_options::overwrite_existing);
    std::fstream f(path("c.h5"), std::ios::in | std::ios::out | std::ios::binary);
    for (int b = 0; b < 16; ++b) {
      f.seekp(static_cast<std::streamoff>(rng.below(size)));
      f.put(static_cast<char>(rng.below(256)));
    }
    f.close();
    try {
      ds::read_dataset(path("c.h5"));  // may still be readable (bytes in unused space / data)
    } catch (const ds::InvalidInput& e) {
      ++refused;
      EXPECT_NE(std::string(e.what()).find("c.h5"), std::string::npos) << e.what();
    }
  }
  SUCCEED() << refused << " of 40 corrupted files refused";
}

TEST_F(DatasetTest, WrongTaskIsRefused) {
  ds::write_dataset(path("d.h5"), sample_dataset());
  expect_error([&] { ds::read_dataset(path("d.h5"), "two_car"); },
               {"d.h5", "task 'toy'", "expected task 'two_car'"});
  const ds::DatasetInfo i = ds::read_dataset_info(path("d.h5"));
  expect_error([&] { ds::check_dataset_dims(i, "toy", 81, 2, "--data d.h5"); },
               {"--data d.h5", "n = 5", "n = 81"});
}

TEST_F(DatasetTest, WriteIsAtomicAndLeavesNoTemporary) {
  ds::write_dataset(path("d.h5"), sample_dataset());
  ds::write_dataset(path("d.h5"), sample_dataset(5, 2, 1, 1));
  EXPECT_EQ(ds::read_dataset(path("d.h5")).attempts.size(), 1u);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1);
}

TEST_F(DatasetTest, InconsistentInputIsRefusedOnWrite) {
  ds::Dataset d = sample_dataset();
  d.attempts[3].x.resize(2);
  expect_error([&] { ds::write_dataset(path("d.h5"), d); }, {"attempt 3", "expected 5"});
  EXPECT_FALSE(fs::exists(path("d.h5")));
}

}  // namespace
