// Loader: every failure mode has its own error code and a message that names the plugin.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>

#include "diffusolve/loader.hpp"

namespace {

std::string test_plugin_dir() {
  return std::getenv("DS_TEST_PLUGIN_DIR");
}
std::string tp(const std::string& file) {
  return test_plugin_dir() + "/" + file;
}

ds::PluginError expect_error(const std::function<void()>& f, ds::PluginErrorCode code) {
  try {
    f();
  } catch (const ds::PluginError& e) {
    EXPECT_EQ(static_cast<int>(e.code()), static_cast<int>(code)) << e.what();
    return e;
  }
  ADD_FAILURE() << "no PluginError thrown";
  return ds::PluginError(code, "");
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

class EnvGuard {
 public:
  EnvGuard(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old, had_ = true;
    ::setenv(name, value.c_str(), 1);
  }
  ~EnvGuard() { had_ ? (void)::setenv(name_, old_.c_str(), 1) : (void)::unsetenv(name_); }

 private:
  const char* name_;
  std::string old_;
  bool had_ = false;
};

TEST(Loader, LoadsTaskByPath) {
  ds::PluginDescription d;
  auto task = ds::load_task(tp("libtoy.so"), &d);
  ASSERT_TRUE(task);
  EXPECT_EQ(task->name(), "toy");
  EXPECT_EQ(d.name, "toy");
  EXPECT_EQ(d.kind, DS_PLUGIN_TASK);
  EXPECT_EQ(task->num_variables(), 2);
}

TEST(Loader, LoadsByNameFromEnvironmentPath) {
  EnvGuard env("DIFFUSOLVE_PLUGIN_PATH", "/nonexistent-dir:" + test_plugin_dir());
  auto task = ds::load_task("toy");
  EXPECT_EQ(task->name(), "toy");
  auto solver = ds::load_solver("toy");  // libsolver_toy.so
  EXPECT_EQ(solver->name(), "toy");
}

TEST(Loader, MissingFileListsEveryPathTried) {
  EnvGuard env("DIFFUSOLVE_PLUGIN_PATH", test_plugin_dir());
  auto e = expect_error([] { ds::load_task("no_such_task"); }, ds::PluginErrorCode::kNotFound);
  EXPECT_TRUE(contains(e.what(), tp("libno_such_task.so"))) << e.what();
  EXPECT_TRUE(contains(e.what(), "no task plugin named 'no_such_task'")) << e.what();
  auto e2 =
      expect_error([] { ds::load_task("./missing/libx.so"); }, ds::PluginErrorCode::kNotFound);
  EXPECT_TRUE(contains(e2.what(), "./missing/libx.so")) << e2.what();
  auto e3 = expect_error([] { ds::load_solver("zzz"); }, ds::PluginErrorCode::kNotFound);
  EXPECT_TRUE(contains(e3.what(), tp("libsolver_zzz.so"))) << e3.what();
  EXPECT_TRUE(contains(e3.what(), tp("libzzz.so"))) << e3.what();
}

TEST(Loader, NotASharedLibraryReportsDlerror) {
  auto e = expect_error([] { ds::load_task(tp("libnot_a_library.so")); },
                        ds::PluginErrorCode::kNotLoadable);
  EXPECT_TRUE(contains(e.what(), "libnot_a_library.so")) << e.what();
  EXPECT_TRUE(contains(e.what(), "not a loadable shared library")) << e.what();
}

TEST(Loader, MissingEntrySymbol) {
  auto e = expect_error([] { ds::load_task(tp("libno_entry.so")); }, ds::PluginErrorCode::kNoEntry);
  EXPECT_TRUE(contains(e.what(), "diffusolve_plugin")) << e.what();
}

TEST(Loader, AbiGuardRefusesOtherHeadersNamingTheDifference) {
  auto e = expect_error([] { ds::load_task(tp("libother_headers.so")); },
                        ds::PluginErrorCode::kAbiMismatch);
  const std::string host = DS_PUBLIC_HEADERS_SHA256;
  EXPECT_TRUE(
      contains(e.what(), "headers 000000000000 (this diffusolve: " + host.substr(0, 12) + ")"))
      << e.what();
  EXPECT_TRUE(contains(e.what(), "rebuild the plugin")) << e.what();
  // Only what differs is named.
  EXPECT_FALSE(contains(e.what(), "compiler")) << e.what();
  EXPECT_FALSE(contains(e.what(), "eigen")) << e.what();
}

TEST(Loader, AbiGuardRefusesAnotherEigenConfiguration) {
  auto e = expect_error([] { ds::load_task(tp("libother_eigen.so")); },
                        ds::PluginErrorCode::kAbiMismatch);
  EXPECT_TRUE(contains(e.what(), "eigen 3.")) << e.what();
  EXPECT_TRUE(contains(e.what(), "align 64")) << e.what();
  // The headers are the same: only Eigen is named.
  EXPECT_TRUE(contains(e.what(), "toolchain: eigen 3.")) << e.what();
  EXPECT_FALSE(contains(e.what(), "headers 0")) << e.what();
}

TEST(Loader, AbiGuardOfThisBuildNamesItsParts) {
  const std::string g = DS_PLUGIN_ABI_GUARD;
  for (const char* key : {"headers=", ";compiler=", ";stdlib=", ";eigen=", ";cxx="})
    EXPECT_TRUE(contains(g, key)) << g;
  EXPECT_EQ(std::string(DS_PUBLIC_HEADERS_SHA256).size(), 64u);
  // The in-tree plugins carry it and load.
  EXPECT_NO_THROW(ds::load_task(tp("libtoy.so")));
}

TEST(Loader, AbiMismatchNamesBothVersions) {
  auto e =
      expect_error([] { ds::load_task(tp("libbad_abi.so")); }, ds::PluginErrorCode::kAbiMismatch);
  EXPECT_TRUE(contains(e.what(), "ABI version " + std::to_string(DS_PLUGIN_ABI_VERSION + 41)))
      << e.what();
  EXPECT_TRUE(contains(e.what(), "ABI version " + std::to_string(DS_PLUGIN_ABI_VERSION)))
      << e.what();
}

TEST(Loader, WrongKind) {
  auto e =
      expect_error([] { ds::load_task(tp("libsolver_toy.so")); }, ds::PluginErrorCode::kWrongKind);
  EXPECT_TRUE(contains(e.what(), "is a solver plugin")) << e.what();
  EXPECT_TRUE(contains(e.what(), "task plugin was expected")) << e.what();
  expect_error([] { ds::load_generator(tp("libtoy.so")); }, ds::PluginErrorCode::kWrongKind);
}

TEST(Loader, ConstructorExceptionDoesNotCrossTheBoundary) {
  auto e = expect_error([] { ds::load_task(tp("libthrowing_ctor.so")); },
                        ds::PluginErrorCode::kCreateFailed);
  EXPECT_TRUE(contains(e.what(), "missing data file 'tables.bin'")) << e.what();
}

TEST(Loader, CurrentDirectoryIsNeverSearchedImplicitly) {
  ::unsetenv("DIFFUSOLVE_PLUGIN_PATH");
  // A directory holding a plugin that is on no search path; make it the current directory.
  char tmpl[] = "/tmp/ds_cwd_XXXXXX";
  ASSERT_NE(::mkdtemp(tmpl), nullptr);
  const std::string dir = tmpl;
  {
    std::ifstream in(tp("libtoy.so"), std::ios::binary);
    std::ofstream out(dir + "/libcwd_only.so", std::ios::binary);
    out << in.rdbuf();
  }
  char old[4096];
  ASSERT_NE(::getcwd(old, sizeof(old)), nullptr);
  ASSERT_EQ(::chdir(dir.c_str()), 0);
  for (const auto& d : ds::plugin_search_path()) EXPECT_NE(d, dir);
  expect_error([] { ds::load_task("cwd_only"); }, ds::PluginErrorCode::kNotFound);
  // A bare file name is looked up on the search path too, not in the current directory.
  auto e = expect_error([] { ds::load_task("libcwd_only.so"); }, ds::PluginErrorCode::kNotFound);
  EXPECT_TRUE(contains(e.what(), "never the current directory: give ./libcwd_only.so")) << e.what();
  // An explicit relative path is fine.
  EXPECT_EQ(ds::load_task("./libcwd_only.so")->name(), "toy");
  ASSERT_EQ(::chdir(old), 0);
  ::unlink((dir + "/libcwd_only.so").c_str());
  ::rmdir(dir.c_str());
}

TEST(Loader, RefusesWorldWritableFile) {
  const std::string copy = test_plugin_dir() + "/libtoy_world_writable.so";
  {
    std::ifstream in(tp("libtoy.so"), std::ios::binary);
    std::ofstream out(copy, std::ios::binary);
    out << in.rdbuf();
  }
  ASSERT_EQ(::chmod(copy.c_str(), 0777), 0);
  auto e = expect_error([&] { ds::load_task(copy); }, ds::PluginErrorCode::kUnsafeFile);
  EXPECT_TRUE(contains(e.what(), "world-writable")) << e.what();
  {
    EnvGuard allow("DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS", "1");
    EXPECT_EQ(ds::load_task(copy)->name(), "toy");
  }
  ::unlink(copy.c_str());
}

TEST(Loader, RefusesFileOwnedByAnotherUser) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to give a file away";
  const std::string copy = test_plugin_dir() + "/libtoy_other_owner.so";
  {
    std::ifstream in(tp("libtoy.so"), std::ios::binary);
    std::ofstream out(copy, std::ios::binary);
    out << in.rdbuf();
  }
  ASSERT_EQ(::chown(copy.c_str(), 65534, 65534), 0);  // nobody
  // The rule is "owned by you or by root"; user 65534 is neither.
  auto e = expect_error([&] { ds::load_task(copy); }, ds::PluginErrorCode::kUnsafeFile);
  EXPECT_TRUE(contains(e.what(), "owned by user id 65534")) << e.what();
  {
    EnvGuard allow("DIFFUSOLVE_ALLOW_UNSAFE_PLUGINS", "1");
    EXPECT_EQ(ds::load_task(copy)->name(), "toy");
  }
  ::unlink(copy.c_str());
}

TEST(Loader, DiscoverFindsPluginsAndReportsBrokenOnes) {
  EnvGuard env("DIFFUSOLVE_PLUGIN_PATH", test_plugin_dir());
  std::vector<std::string> errors;
  const auto found = ds::discover_plugins(&errors);
  bool toy = false, solver = false;
  for (const auto& p : found) {
    toy = toy || (p.name == "toy" && p.kind == DS_PLUGIN_TASK);
    solver = solver || (p.name == "toy" && p.kind == DS_PLUGIN_SOLVER);
  }
  EXPECT_TRUE(toy);
  EXPECT_TRUE(solver);
  EXPECT_GE(errors.size(), 3u);  // not_a_library, no_entry, bad_abi
}

TEST(Loader, ObjectOutlivesNothingElse) {
  // The library stays loaded while the object lives, even after the description is gone.
  std::shared_ptr<ds::Task> task;
  { task = ds::load_task(tp("libtoy.so")); }
  ds::Rng rng(3);
  EXPECT_EQ(task->sample_condition(rng).size(), 1);
}

}  // namespace
