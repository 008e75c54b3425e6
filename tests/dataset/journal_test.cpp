// The collection journal: records survive reopening, a torn tail (kill mid-write) is cut, and a
// journal of another collection is refused.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "diffusolve/journal.hpp"

namespace {

namespace fs = std::filesystem;

ds::Attempt attempt(std::uint64_t job, int n) {
  ds::Attempt a;
  a.job = job;
  a.condition = static_cast<std::int32_t>(job / 3);
  a.guess = static_cast<std::int32_t>(job % 3);
  a.guess_seed = 99;
  a.objective = 1.5 * static_cast<double>(job);
  a.max_violation = 1e-9;
  a.status = 0;
  a.iterations = 7;
  a.time_s = 0.25;
  a.verified = job % 2 == 0;
  a.x = ds::Vec::LinSpaced(n, 0.0, static_cast<double>(job));
  return a;
}

std::string temp_path() {
  return (fs::temp_directory_path() / ("ds_journal_" + std::to_string(::getpid()))).string();
}

TEST(Journal, RecordsSurviveReopening) {
  const std::string p = temp_path();
  fs::remove(p);
  {
    std::vector<ds::Attempt> none;
    ds::AttemptJournal j(p, "key", 4, &none);
    EXPECT_TRUE(none.empty());
    for (std::uint64_t k = 0; k < 10; ++k) j.append(attempt(k, 4));
  }
  std::vector<ds::Attempt> got;
  ds::AttemptJournal j(p, "key", 4, &got);
  ASSERT_EQ(got.size(), 10u);
  for (std::uint64_t k = 0; k < 10; ++k) {
    EXPECT_EQ(got[k].job, k);
    EXPECT_EQ(got[k].verified, k % 2 == 0);
    EXPECT_EQ(got[k].x, attempt(k, 4).x);
  }
  j.reset();
  std::vector<ds::Attempt> after;
  ds::AttemptJournal j2(p, "key", 4, &after);
  EXPECT_TRUE(after.empty());
  j2.remove();
  EXPECT_FALSE(fs::exists(p));
}

TEST(Journal, TornTailIsCutAtEveryByte) {
  const std::string p = temp_path();
  fs::remove(p);
  {
    std::vector<ds::Attempt> none;
    ds::AttemptJournal j(p, "key", 3, &none);
    for (std::uint64_t k = 0; k < 3; ++k) j.append(attempt(k, 3));
  }
  const auto full = fs::file_size(p);
  const std::string copy = p + ".full";
  fs::copy_file(p, copy, fs::copy_options::overwrite_existing);
  const std::uintmax_t record = 8 + 8 + 4 + 4 + 8 + 8 + 8 + 1 + 4 + 8 + 1 + 3 * 8;
  for (std::uintmax_t cut = 1; cut < record; ++cut) {
    fs::copy_file(copy, p, fs::copy_options::overwrite_existing);
    fs::resize_file(p, full - cut);
    std::vector<ds::Attempt> got;
    ds::AttemptJournal j(p, "key", 3, &got);
    ASSERT_EQ(got.size(), 2u) << "cut " << cut;
    j.append(attempt(7, 3));  // appending after recovery continues cleanly
    std::vector<ds::Attempt> again;
    ds::AttemptJournal j2(p, "key", 3, &again);
    ASSERT_EQ(again.size(), 3u);
    EXPECT_EQ(again.back().job, 7u);
  }
  // A flipped byte inside the last record: CRC mismatch, record dropped.
  fs::copy_file(copy, p, fs::copy_options::overwrite_existing);
  {
    std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(full - 5));
    f.put('\x7f');
  }
  std::vector<ds::Attempt> got;
  ds::AttemptJournal j(p, "key", 3, &got);
  EXPECT_EQ(got.size(), 2u);
  fs::remove(p);
  fs::remove(copy);
}

TEST(Journal, ForeignJournalIsRefused) {
  const std::string p = temp_path();
  fs::remove(p);
  {
    std::vector<ds::Attempt> none;
    ds::AttemptJournal j(p, "key-A", 3, &none);
  }
  std::vector<ds::Attempt> got;
  try {
    ds::AttemptJournal j(p, "key-B", 3, &got);
    ADD_FAILURE() << "no error";
  } catch (const ds::InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("another collection"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ds::AttemptJournal(p, "key-A", 4, &got), ds::InvalidInput);
  std::ofstream(p) << "garbage garbage garbage";
  EXPECT_THROW(ds::AttemptJournal(p, "key-A", 3, &got), ds::InvalidInput);
  fs::remove(p);
}

TEST(Journal, Crc32MatchesTheStandardCheckValue) {
  EXPECT_EQ(ds::crc32("123456789", 9), 0xCBF43926u);
}

}  // namespace
