#include <gtest/gtest.h>

#include "diffusolve/options.hpp"

namespace {

ds::OptionSet make() {
  return ds::OptionSet({{"tol", ds::OptionType::kDouble, "1e-8", "tolerance", {}, 0, 1},
                        {"max_iter", ds::OptionType::kInt, "100", "limit", {}, 1, 1e9},
                        {"exact", ds::OptionType::kBool, "false", "flag"},
                        {"mode", ds::OptionType::kString, "a", "mode", {"a", "b"}}});
}

std::string message(const std::function<void()>& f) {
  try {
    f();
  } catch (const ds::InvalidInput& e) {
    return e.what();
  }
  return "";
}

TEST(Options, DefaultsAndSet) {
  auto o = make();
  EXPECT_DOUBLE_EQ(o.get_double("tol"), 1e-8);
  EXPECT_FALSE(o.is_set("tol"));
  o.set("tol", "1e-6");
  EXPECT_TRUE(o.is_set("tol"));
  EXPECT_DOUBLE_EQ(o.get_double("tol"), 1e-6);
  o.set_assignment("max_iter=7");
  EXPECT_EQ(o.get_int("max_iter"), 7);
  o.set("exact", "yes");
  EXPECT_TRUE(o.get_bool("exact"));
  o.set("mode", "b");
  EXPECT_EQ(o.get_string("mode"), "b");
}

TEST(Options, ClearErrors) {
  auto o = make();
  EXPECT_NE(message([&] {
              o.set("nope", "1");
            }).find("unknown option 'nope' (known options: tol, max_iter, exact, mode)"),
            std::string::npos);
  EXPECT_NE(message([&] {
              o.set("tol", "abc");
            }).find("option 'tol': invalid value 'abc' (expected a finite number in [0, 1])"),
            std::string::npos);
  EXPECT_NE(message([&] { o.set("tol", "nan"); }).find("invalid value 'nan'"), std::string::npos);
  EXPECT_NE(message([&] { o.set("max_iter", "0"); }).find("an integer in [1, 1e+09]"),
            std::string::npos);
  EXPECT_NE(message([&] { o.set("max_iter", "1.5"); }).find("invalid value '1.5'"),
            std::string::npos);
  EXPECT_NE(message([&] { o.set("mode", "c"); }).find("one of: a, b"), std::string::npos);
  EXPECT_NE(message([&] { o.set_assignment("tol"); }).find("expected NAME=VALUE"),
            std::string::npos);
  EXPECT_DOUBLE_EQ(o.get_double("tol"), 1e-8);  // failed sets change nothing
}

}  // namespace
