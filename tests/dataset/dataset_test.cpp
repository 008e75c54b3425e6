// ds_dataset: HDF5 round trips (float64 exact, float32 to float precision), and every kind of bad
// file refused with a message naming the file and the problem.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include "diffusolve/dataset.hpp"
#include "diffusolve/model_file.hpp"
#include "diffusolve/rng.hpp"
#include "diffusolve/seal.hpp"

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
  expect_error([&] { ds::read_dataset(path("text.h5")); }, {"text.h5", "not a diffusolve file"});
}

TEST_F(DatasetTest, TruncatedFileIsRefused) {
  ds::write_dataset(path("d.h5"), sample_dataset(50, 2, 10, 20));
  const auto size = fs::file_size(path("d.h5"));
  for (double frac : {0.1, 0.5, 0.9, 0.99}) {
    fs::copy_file(path("d.h5"), path("t.h5"), fs::copy_options::overwrite_existing);
    fs::resize_file(path("t.h5"), static_cast<std::uintmax_t>(frac * static_cast<double>(size)));
    expect_error([&] { ds::read_dataset(path("t.h5")); }, {"t.h5", "truncated"});
  }
  fs::resize_file(path("t.h5"), 100);  // shorter than the seal itself
  expect_error([&] { ds::read_dataset(path("t.h5")); }, {"t.h5", "truncated"});
}

// A sealed file's bytes from `from` on, written to `to` (an HDF5 file without the seal).
void strip_seal(const std::string& from, const std::string& to) {
  std::ifstream in(from, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(ds::kSealBytes));
  std::ofstream(to, std::ios::binary) << in.rdbuf();
}

TEST_F(DatasetTest, SealNamesWhatTheFileIs) {
  ds::write_dataset(path("d.h5"), sample_dataset());
  const ds::Seal s = ds::check_seal(path("d.h5"), "d", "dataset", ds::kDatasetSchemaVersion);
  EXPECT_EQ(s.task, "toy");
  EXPECT_EQ(s.payload_bytes + ds::kSealBytes, fs::file_size(path("d.h5")));
  // Another kind, another version, appended bytes, a file without the seal.
  expect_error([&] { ds::read_model_file(path("d.h5")); },
               {"d.h5", "is a diffusolve dataset file, not a model file"});
  {
    std::fstream f(path("d.h5"), std::ios::in | std::ios::out | std::ios::binary);
    std::string head(ds::kSealBytes, '\0');
    f.read(head.data(), static_cast<std::streamsize>(head.size()));
    const auto at = head.find("schema_version 1\n");
    ASSERT_NE(at, std::string::npos);
    f.seekp(static_cast<std::streamoff>(at + 15));
    f.put('7');
  }
  expect_error([&] { ds::read_dataset(path("d.h5")); },
               {"d.h5", "schema version 7", "reads version 1"});
  ds::write_dataset(path("d.h5"), sample_dataset());
  std::ofstream(path("d.h5"), std::ios::app | std::ios::binary) << "tail";
  expect_error([&] { ds::read_dataset(path("d.h5")); }, {"d.h5", "4 bytes more than its seal"});
  ds::write_dataset(path("d.h5"), sample_dataset());
  strip_seal(path("d.h5"), path("legacy.h5"));
  expect_error([&] { ds::read_dataset(path("legacy.h5")); },
               {"legacy.h5", "without diffusolve's integrity seal", "dsrun data seal"});
  expect_error([&] { ds::read_dataset_info(path("legacy.h5")); }, {"legacy.h5", "seal"});
}

TEST_F(DatasetTest, MalformedSealsAreRefusedByName) {
  const std::string good =
      "diffusolve-seal 1\nkind dataset\nschema_version 1\ntask toy\ngenerator -\n"
      "payload_bytes 10\npayload_sha256 " +
      std::string(64, 'a') + "\n";
  EXPECT_EQ(ds::parse_seal(good, "x").task, "toy");
  for (const std::string& bad :
       {std::string("diffusolve-seal 1\nkind dataset\n"),  // missing lines
        good.substr(0, good.size() - 1),                   // cut off
        good + "extra field\n",                            // unknown line
        std::string("diffusolve-seal 1\nkind dataset\nkind model\n"),
        std::string("diffusolve-seal 1\nkind  dataset\n"), good + std::string(3, '\0') + "x"}) {
    try {
      ds::parse_seal(bad, "seal of f.h5");
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const ds::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find("seal of f.h5"), std::string::npos) << e.what();
    }
  }
  std::string big = good;
  big.replace(big.find("payload_bytes 10"), 16, "payload_bytes 99999999999999999999999");
  expect_error([&] { ds::parse_seal(big, "f"); }, {"payload_bytes"});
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
      ds::read_dataset(path("c.h5"));
    } catch (const ds::InvalidInput& e) {
      ++refused;
      EXPECT_NE(std::string(e.what()).find("c.h5"), std::string::npos) << e.what();
    }
  }
  // The seal catches every damaged copy before HDF5 parses it.
  EXPECT_EQ(refused, 40);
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
