// The record schema: one writer and one reader (diffusolve/experiment/records.hpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <string>

#include "diffusolve/experiment/records.hpp"

namespace {

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "/ds_records_" + std::to_string(::getpid()) + "_" + name;
}

ds::ExperimentRecord sample_record(int index) {
  ds::ExperimentRecord r;
  r.index = index;
  r.condition = index % 2;
  r.sample = index / 2;
  r.sample_time_s = 0.25;
  r.success = index % 3 != 0;
  r.y = (ds::Vec(2) << 1.5, -2.0).finished();
  r.x0 = (ds::Vec(3) << 0.1, 0.2, 0.3).finished();
  r.job.index = index;
  r.job.result.status = r.success ? ds::SolveStatus::kConverged : ds::SolveStatus::kIterationLimit;
  r.job.result.x = (ds::Vec(3) << 1.0, std::numeric_limits<double>::quiet_NaN(), 3.0).finished();
  r.job.result.iterations = 17 + index;
  r.job.result.evaluations = 40;
  r.job.result.jacobian_evaluations = 18;
  r.job.result.wall_time_s = 0.125;
  r.job.result.solver_code = -1;
  r.job.result.solver_message = "a message, with \"quotes\"";
  r.job.final.feasible = r.success;
  r.job.final.objective = index == 2 ? std::numeric_limits<double>::quiet_NaN() : 4.5 + index;
  r.job.final.max_violation = 1e-9;
  r.job.final.violation = 2e-9;
  r.job.raw.violation = 3.5;
  r.job.raw.feasible = false;
  r.job.error = index == 1 ? "worker died" : "";
  r.job.diagnostics = {{"min_distance", 0.5 + index}, {"nan_one", std::nan("")}};
  return r;
}

void expect_same(const ds::ExperimentRecord& a, const ds::ExperimentRecord& b) {
  const auto same_number = [](double u, double v) {
    return (std::isnan(u) && std::isnan(v)) || u == v;
  };
  const auto same_vec = [&](const ds::Vec& u, const ds::Vec& v) {
    if (u.size() != v.size()) return false;
    for (Eigen::Index i = 0; i < u.size(); ++i)
      if (!same_number(u[i], v[i])) return false;
    return true;
  };
  EXPECT_EQ(a.index, b.index);
  EXPECT_EQ(a.condition, b.condition);
  EXPECT_EQ(a.sample, b.sample);
  EXPECT_EQ(a.success, b.success);
  EXPECT_EQ(a.job.result.status, b.job.result.status);
  EXPECT_EQ(a.job.result.iterations, b.job.result.iterations);
  EXPECT_EQ(a.job.result.evaluations, b.job.result.evaluations);
  EXPECT_EQ(a.job.result.jacobian_evaluations, b.job.result.jacobian_evaluations);
  EXPECT_EQ(a.job.result.solver_code, b.job.result.solver_code);
  EXPECT_EQ(a.job.result.solver_message, b.job.result.solver_message);
  EXPECT_EQ(a.job.error, b.job.error);
  EXPECT_EQ(a.job.final.feasible, b.job.final.feasible);
  EXPECT_EQ(a.job.raw.feasible, b.job.raw.feasible);
  EXPECT_TRUE(same_number(a.job.final.objective, b.job.final.objective));
  EXPECT_TRUE(same_number(a.job.final.max_violation, b.job.final.max_violation));
  EXPECT_TRUE(same_number(a.job.final.violation, b.job.final.violation));
  EXPECT_TRUE(same_number(a.job.raw.violation, b.job.raw.violation));
  EXPECT_TRUE(same_number(a.job.result.wall_time_s, b.job.result.wall_time_s));
  EXPECT_TRUE(same_number(a.sample_time_s, b.sample_time_s));
  EXPECT_TRUE(same_vec(a.y, b.y));
  EXPECT_TRUE(same_vec(a.x0, b.x0));
  EXPECT_TRUE(same_vec(a.job.result.x, b.job.result.x));
  ASSERT_EQ(a.job.diagnostics.size(), b.job.diagnostics.size());
  for (const auto& [k, v] : a.job.diagnostics) {
    ASSERT_TRUE(b.job.diagnostics.count(k)) << k;
    EXPECT_TRUE(same_number(v, b.job.diagnostics.at(k))) << k;
  }
}

TEST(RecordSchema, JsonRoundTripKeepsEveryFieldAndNaN) {
  for (int i = 0; i < 4; ++i) {
    const ds::ExperimentRecord r = sample_record(i);
    const nlohmann::json j = ds::record_json(r);
    EXPECT_EQ(j.at("schema").get<int>(), ds::kRecordSchemaVersion);
    // Text and back, as on disk.
    const ds::ExperimentRecord back = ds::record_from_json(nlohmann::json::parse(j.dump()), "test");
    expect_same(r, back);
    // Written again, the text is the same byte for byte (the oracle reference's hash depends on
    // it whether its cells ran now or were read back).
    EXPECT_EQ(ds::record_json(back).dump(), j.dump());
  }
}

TEST(RecordSchema, TheKeysUsersScriptAgainstAreAllThere) {
  const nlohmann::json j = ds::record_json(sample_record(1));
  for (const char* key : {"schema",
                          "index",
                          "condition",
                          "sample",
                          "y",
                          "status",
                          "success",
                          "feasible",
                          "objective",
                          "max_violation",
                          "violation",
                          "raw_violation",
                          "raw_feasible",
                          "iterations",
                          "evaluations",
                          "jacobian_evaluations",
                          "solve_time_s",
                          "sample_time_s",
                          "solver_code",
                          "solver_message",
                          "error",
                          "diagnostics",
                          "x0",
                          "x"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j.at("status").get<std::string>(), "converged");
}

TEST(RecordSchema, WriterAndReaderAgreeAndAppendKeepsWhatIsThere) {
  const std::string path = temp_path("records.jsonl");
  {
    ds::RecordWriter w(path);
    w.write(sample_record(0));
    w.write(sample_record(1));
    w.close();
  }
  {
    ds::RecordWriter w(path, ds::RecordFormat::kJsonl, /*append=*/true);
    w.write(sample_record(2));
  }
  const std::vector<ds::ExperimentRecord> back = ds::read_records(path);
  ASSERT_EQ(back.size(), 3u);
  for (int i = 0; i < 3; ++i) expect_same(sample_record(i), back[static_cast<std::size_t>(i)]);
  std::remove(path.c_str());
}

TEST(RecordSchema, CsvHasItsHeaderOnceAndOneRowPerRecord) {
  const std::string path = temp_path("records.csv");
  {
    ds::RecordWriter w(path, ds::RecordFormat::kCsv);
    w.write(sample_record(0));
  }
  {
    ds::RecordWriter w(path, ds::RecordFormat::kCsv, /*append=*/true);
    w.write(sample_record(1));
  }
  std::ifstream in(path);
  std::string line;
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0].rfind("index,condition,sample,status,success", 0), 0u);
  EXPECT_EQ(lines[2].rfind("1,1,0,converged,1,1,", 0), 0u) << lines[2];
  std::remove(path.c_str());
}

TEST(RecordSchema, RecordsWithoutTheSchemaKeyAreSchemaOne) {
  nlohmann::json j = ds::record_json(sample_record(1));
  j.erase("schema");
  expect_same(sample_record(1), ds::record_from_json(j, "old file line 1"));
}

TEST(RecordSchema, ANewerSchemaIsRefusedByName) {
  nlohmann::json j = ds::record_json(sample_record(1));
  j["schema"] = ds::kRecordSchemaVersion + 1;
  try {
    ds::record_from_json(j, "new.jsonl line 7");
    FAIL() << "a newer schema was read";
  } catch (const ds::InvalidInput& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("new.jsonl line 7"), std::string::npos) << m;
    EXPECT_NE(m.find("schema " + std::to_string(ds::kRecordSchemaVersion + 1)), std::string::npos)
        << m;
  }
  j["schema"] = "one";
  EXPECT_THROW(ds::record_from_json(j, "x"), ds::InvalidInput);
}

TEST(RecordSchema, BadFilesNameTheFileTheLineAndTheKey) {
  const std::string path = temp_path("bad.jsonl");
  nlohmann::json j = ds::record_json(sample_record(1));
  j.erase("objective");
  {
    std::ofstream out(path);
    out << ds::record_json(sample_record(0)).dump() << "\n\n" << j.dump() << "\n";
  }
  try {
    ds::read_records(path);
    FAIL() << "a record without 'objective' was read";
  } catch (const ds::InvalidInput& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path + " line 3"), std::string::npos) << m;
    EXPECT_NE(m.find("'objective'"), std::string::npos) << m;
  }
  {
    std::ofstream out(path);
    out << "{not json\n";
  }
  EXPECT_THROW(ds::read_records(path), ds::InvalidInput);
  std::remove(path.c_str());
  EXPECT_THROW(ds::read_records(path), ds::InvalidInput);  // missing file
  EXPECT_THROW(ds::record_from_json(nlohmann::json::array(), "x"), ds::InvalidInput);
}

TEST(RecordSchema, FormatNames) {
  EXPECT_EQ(ds::record_format_from_string("jsonl", "--records-format"), ds::RecordFormat::kJsonl);
  EXPECT_EQ(ds::record_format_from_string("csv", "--records-format"), ds::RecordFormat::kCsv);
  try {
    ds::record_format_from_string("xml", "--records-format");
    FAIL();
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("--records-format xml"), std::string::npos);
  }
}

TEST(RecordSchema, SummaryJsonCarriesTheProtocolKeys) {
  std::vector<ds::ExperimentRecord> recs;
  for (int i = 0; i < 6; ++i) {
    ds::ExperimentRecord r = sample_record(i);
    r.job.result.x = (ds::Vec(3) << 1.0, 2.0, 3.0 + (i % 2)).finished();
    recs.push_back(r);
  }
  const std::vector<ds::Vec> conds = {recs[0].y, recs[1].y};
  const ds::SolutionMetric same = ds::solution_metric(ds::Vec::Zero(3), ds::Vec::Constant(3, 10));
  const nlohmann::json s = ds::summary_json(ds::summarise(recs, conds, same));
  EXPECT_EQ(s.at("samples").get<int>(), 6);
  EXPECT_EQ(s.at("successes").get<int>(), 4);
  EXPECT_EQ(s.at("per_condition").size(), 2u);
  EXPECT_TRUE(s.at("time_s").contains("q25"));
  ASSERT_EQ(s.at("failures").size(), 1u);  // records 0 and 3: the same status and message
  EXPECT_EQ(s.at("failures")[0].at("count").get<int>(), 2);
}

TEST(RecordSchema, ACollectionsAttemptIsItsRecordAndBack) {
  // What `dsrun collect` keeps of a record, and `dsrun data export` gives back.
  const ds::ExperimentRecord r = sample_record(4);
  const ds::Attempt a = ds::attempt_from_record(r, 77, 12345, 1, 3);
  EXPECT_EQ(a.job, 77u);
  EXPECT_EQ(a.condition, r.condition);
  EXPECT_EQ(a.guess, r.sample);
  EXPECT_EQ(a.guess_seed, 12345u);
  EXPECT_EQ(a.proposer, 1);
  EXPECT_EQ(a.verified, r.success);
  EXPECT_EQ(a.status, static_cast<std::int8_t>(r.job.result.status));
  EXPECT_EQ(a.iterations, r.job.result.iterations);
  EXPECT_DOUBLE_EQ(a.time_s, r.job.result.wall_time_s);
  EXPECT_DOUBLE_EQ(a.objective, r.job.final.objective);
  EXPECT_DOUBLE_EQ(a.max_violation, r.job.final.max_violation);
  EXPECT_EQ(a.x.size(), 3);
  EXPECT_EQ(a.x[0], 1.0);
  EXPECT_TRUE(std::isnan(a.x[1]));
  // A point of another size (a crashed solve) is kept as NaN of the task's size.
  EXPECT_TRUE(ds::attempt_from_record(r, 77, 1, 0, 5).x.array().isNaN().all());

  const ds::ExperimentRecord back = ds::record_from_attempt(a, r.y, 1e-6);
  EXPECT_EQ(back.index, 77);
  EXPECT_EQ(back.condition, r.condition);
  EXPECT_EQ(back.sample, r.sample);
  EXPECT_EQ(back.success, r.success);
  EXPECT_EQ(back.y, r.y);
  EXPECT_EQ(back.job.result.status, r.job.result.status);
  EXPECT_EQ(back.job.result.iterations, r.job.result.iterations);
  EXPECT_DOUBLE_EQ(back.job.final.objective, r.job.final.objective);
  EXPECT_EQ(back.job.result.x.size(), 3);
  EXPECT_EQ(back.job.result.x[2], 3.0);
  EXPECT_TRUE(back.job.final.feasible);  // max violation 1e-9 <= 1e-6
  EXPECT_FALSE(ds::record_from_attempt(a, r.y, 1e-10).job.final.feasible);
  EXPECT_TRUE(std::isnan(back.job.raw.violation));  // not in a dataset
  // It goes through the one writer and reader like any record.
  const ds::ExperimentRecord read = ds::record_from_json(ds::record_json(back), "test");
  EXPECT_EQ(ds::record_json(read).dump(), ds::record_json(back).dump());  // NaN != NaN as JSON
}

}  // namespace
