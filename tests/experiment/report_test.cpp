// A whole sweep through the library (diffusolve/experiment/run_sweep.hpp) and its report
// (report.hpp): resume, honest progress, refusals before anything is written, and the renderer
// that turns report.json alone into the same report.md, tables and figures. On the test plugins
// toy + solver_toy, solved in process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "diffusolve/experiment/report.hpp"
#include "diffusolve/experiment/run_sweep.hpp"
#include "test_support.hpp"

namespace {

namespace fs = std::filesystem;

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

struct SweepFixture {
  ds::Sweep sweep;
  ds::SweepRunSettings settings;

  SweepFixture() {
    // The test plugins by name (libtoy.so, libsolver_toy.so), as a sweep file names them.
    const std::string dir = fs::path(ds::test::test_plugin_path("libtoy.so")).parent_path();
    ::setenv("DIFFUSOLVE_PLUGIN_PATH", dir.c_str(), 1);
    sweep.tasks = {"toy"};
    sweep.solvers = {"toy"};
    sweep.generators = {"uniform"};
    sweep.samples = 6;
    sweep.seeds = 2;
    sweep.oracle = true;
    settings.in_process = true;
    settings.out = ::testing::TempDir() + "/ds_report_test_" + std::to_string(::getpid()) + "_" +
                   ::testing::UnitTest::GetInstance()->current_test_info()->name();
    settings.command_line = "report_test";
    fs::remove_all(settings.out);
  }
  ~SweepFixture() {
    fs::remove_all(settings.out);
    fs::remove_all(settings.out + "-copy");
  }
};

TEST(RunSweep, RunsEveryCellThenResumesThem) {
  SweepFixture f;
  const ds::SweepOutcome first = ds::run_sweep(f.sweep, f.settings);
  EXPECT_EQ(first.cells, 4);  // uniform and the oracle, 2 seeds each
  EXPECT_EQ(first.cells_run, 4);
  EXPECT_EQ(first.cells_missing, 0);
  EXPECT_TRUE(first.reported);
  const nlohmann::json report = ds::read_report(f.settings.out + "/report.json");
  ASSERT_EQ(report["rows"].size(), 2u);
  EXPECT_EQ(report["rows"][0]["method"], "uniform");
  EXPECT_EQ(report["rows"][0]["samples"], 12);
  EXPECT_EQ(report["rows"][0]["per_seed"]["seed"], (std::vector<int>{1, 2}));
  EXPECT_TRUE(report["rows"][1]["is_bound"].get<bool>());
  const ds::SweepOutcome again = ds::run_sweep(f.sweep, f.settings);
  EXPECT_EQ(again.cells_run, 0);
  EXPECT_EQ(again.cells_resumed, 4);
  EXPECT_EQ(ds::read_report(f.settings.out + "/report.json")["rows"], report["rows"]);
}

TEST(RunSweep, ProgressCountsResumedGuessesApart) {
  SweepFixture f;
  f.sweep.oracle = false;
  f.sweep.seeds = 1;
  ds::run_sweep(f.sweep, f.settings);
  f.sweep.seeds = 2;  // seed 1 is done: only seed 2 runs
  ds::SweepProgress last;
  int calls = 0;
  ds::SweepEvents ev;
  ev.progress = [&](const ds::SweepProgress& p) {
    last = p;
    ++calls;
  };
  const ds::SweepOutcome o = ds::run_sweep(f.sweep, f.settings, ev);
  EXPECT_EQ(o.cells_run, 1);
  EXPECT_EQ(o.cells_resumed, 1);
  EXPECT_EQ(calls, 6);          // one per guess solved now
  EXPECT_EQ(last.resumed, 6u);  // seed 1's guesses: done, but not by this run
  EXPECT_EQ(last.done, 12u);
  EXPECT_EQ(last.total, 12u);
}

TEST(RunSweep, RefusesABadOptionBeforeWritingAnything) {
  SweepFixture f;
  f.settings.generator_options = {"no_such_option=1"};
  try {
    ds::run_sweep(f.sweep, f.settings);
    FAIL() << "a generator option no plugin has was accepted";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_option"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(f.settings.out));
  f.settings.generator_options.clear();
  f.sweep.generators = {"no-such-generator"};
  EXPECT_ANY_THROW(ds::run_sweep(f.sweep, f.settings));
  EXPECT_FALSE(fs::exists(f.settings.out));
}

TEST(Report, RendersTheSameFilesFromReportJsonAlone) {
  SweepFixture f;
  ds::run_sweep(f.sweep, f.settings);
  const std::string& out = f.settings.out;
  const std::string copy = out + "-copy";
  // Only the document: no plugin, cell or model is read (the cells are gone).
  fs::remove_all(out + "/cells");
  ds::render_report(ds::read_report(out + "/report.json"), copy, out);
  for (const char* file : {"report.md", "table1.csv", "table2.csv", "table3.csv"})
    EXPECT_TRUE(slurp(copy + "/" + file) == slurp(out + "/" + file)) << file << " differs";
  int figures = 0;
  for (const auto& e : fs::directory_iterator(out + "/figures")) {
    if (e.path().extension() != ".svg") continue;
    ++figures;
    EXPECT_TRUE(slurp(copy + "/figures/" + e.path().filename().string()) ==
                slurp(e.path().string()))
        << e.path() << " differs";
  }
  EXPECT_GE(figures, 2);  // the time histogram and the cut-off curve at least
  EXPECT_NE(slurp(out + "/report.md").find("## Table 2"), std::string::npos);
  // Figures the text quotes come from the document, not from the renderer: change them there.
  nlohmann::json doc = ds::read_report(out + "/report.json");
  ASSERT_TRUE(doc["tasks"][0].contains("vendi_bandwidth"));
  ASSERT_TRUE(doc["tasks"][0]["worker_use"].is_number());
  doc["tasks"][0]["vendi_bandwidth"] = 12.5;
  doc["tasks"][0]["worker_use"] = 0.375;
  fs::remove_all(copy);
  ds::render_report(doc, copy, out);
  const std::string md = slurp(copy + "/report.md");
  EXPECT_NE(md.find("toy 12.5, fixed per task"), std::string::npos) << md.substr(0, 3000);
  EXPECT_NE(md.find("at 38% worker use"), std::string::npos) << md.substr(0, 3000);
}

TEST(Report, RefusesWhatIsNotAReport) {
  SweepFixture f;
  fs::create_directories(f.settings.out);
  const std::string path = f.settings.out + "/report.json";
  std::ofstream(path) << "{\"rows\": []}\n";
  try {
    ds::read_report(path);
    FAIL() << "a document without provenance was read as a report";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("provenance"), std::string::npos) << e.what();
  }
  std::ofstream(path) << "not json";
  EXPECT_THROW(ds::read_report(path), ds::InvalidInput);
  EXPECT_THROW(ds::read_report(f.settings.out + "/none.json"), ds::InvalidInput);
  EXPECT_THROW(ds::render_report(nlohmann::json::object(), f.settings.out), ds::InvalidInput);
}

}  // namespace
