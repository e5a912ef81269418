// The export's directory handling (export_files.h): a directory appears
// whole or not at all, and the errors name the directory. The files' own
// contents are read back by VTK and LAMMPS in python/tests/test_export.py.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "client/export_files.h"

namespace granlab::exporter {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("granlab-export-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                               "-" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  TempDir() { fs::remove_all(path), fs::create_directories(path); }
  ~TempDir() { fs::remove_all(path); }
};

bool only(const fs::path& dir, const std::vector<std::string>& names) {
  std::vector<std::string> got;
  for (const auto& e : fs::directory_iterator(dir)) got.push_back(e.path().filename().string());
  std::sort(got.begin(), got.end());
  return got == names;
}

Status write_two(const fs::path& tmp, bool fail) {
  std::ofstream(tmp / "a.txt") << "a";
  if (fail) return Status::Io("the second file failed");
  std::ofstream(tmp / "b.txt") << "b";
  return Status::Ok();
}

TEST(ExportDirectory, AppearsWholeOnSuccessAndNotAtAllOnFailure) {
  TempDir t;
  ASSERT_TRUE(write_directory(t.path / "ok", [](const fs::path& tmp) { return write_two(tmp, false); }).ok());
  EXPECT_TRUE(only(t.path / "ok", {"a.txt", "b.txt"}));
  const Status st = write_directory(t.path / "bad", [](const fs::path& tmp) { return write_two(tmp, true); });
  EXPECT_EQ(st.message(), "the second file failed");
  EXPECT_TRUE(only(t.path, {"ok"})) << "the failed export left its directory or its partial copy";
}

TEST(ExportDirectory, TakesAnEmptyDirectoryAndRefusesAFullOneOrAFile) {
  TempDir t;
  fs::create_directory(t.path / "empty");
  ASSERT_TRUE(write_directory(t.path / "empty", [](const fs::path& tmp) { return write_two(tmp, false); }).ok());
  EXPECT_TRUE(only(t.path / "empty", {"a.txt", "b.txt"}));
  const Status full = write_directory(t.path / "empty", [](const fs::path& tmp) { return write_two(tmp, false); });
  EXPECT_EQ(full.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(full.message().find("is not empty"), std::string::npos) << full.message();
  std::ofstream(t.path / "file") << "x";
  const Status file = write_directory(t.path / "file", [](const fs::path& tmp) { return write_two(tmp, false); });
  EXPECT_NE(file.message().find("exists and is not a directory"), std::string::npos) << file.message();
  const Status deep = write_directory(t.path / "no" / "such", [](const fs::path& tmp) { return write_two(tmp, false); });
  EXPECT_NE(deep.message().find("is not a directory"), std::string::npos) << deep.message();
  EXPECT_TRUE(only(t.path, {"empty", "file"}));
}

TEST(ExportFiles, RefuseAFormat1SnapshotNamingItsState) {
  SnapshotRecord s;
  s.format = 1;
  s.index = 41;
  const Status st = check_exportable(s);
  EXPECT_EQ(st.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(st.message().find("state 41"), std::string::npos) << st.message();
  s.format = 2;
  EXPECT_TRUE(check_exportable(s).ok());
}

}  // namespace
}  // namespace granlab::exporter
