#include "src/util/atomic_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "src/util/input_error.h"

namespace vsl::util {
namespace {

bool Exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

std::string Slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string TempName(const std::string& stem) {
  return ::testing::TempDir() + "/atomic_test_" + std::to_string(::getpid()) + "_" + stem;
}

TEST(AtomicFileTest, TempIsInSameDirectoryAndNamedByPid) {
  AtomicOutput out("/some/dir/file.h5");
  EXPECT_EQ(out.temp_path(), "/some/dir/file.h5.tmp." + std::to_string(::getpid()));
  EXPECT_EQ(out.final_path(), "/some/dir/file.h5");
  EXPECT_FALSE(out.committed());
}

TEST(AtomicFileTest, CommitRenamesIntoPlace) {
  const std::string path = TempName("commit.txt");
  std::string temp;
  {
    AtomicOutput out(path);
    temp = out.temp_path();
    std::ofstream(temp) << "hello";
    EXPECT_FALSE(Exists(path));  // nothing visible before Commit
    out.Commit();
    EXPECT_TRUE(out.committed());
  }
  EXPECT_EQ(Slurp(path), "hello");
  EXPECT_FALSE(Exists(temp));
  std::remove(path.c_str());
}

TEST(AtomicFileTest, NoFileWhenNotCommitted) {
  const std::string path = TempName("abandon.txt");
  std::string temp;
  try {
    AtomicOutput out(path);
    temp = out.temp_path();
    std::ofstream(temp) << "partial";
    throw std::runtime_error("writer failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_FALSE(Exists(path));
  EXPECT_FALSE(Exists(temp));
}

TEST(AtomicFileTest, FailedOutputKeepsPreviousFile) {
  const std::string path = TempName("keep.txt");
  WriteFileAtomic(path, "old");
  {
    AtomicOutput out(path);
    std::ofstream(out.temp_path()) << "new but failed";
  }
  EXPECT_EQ(Slurp(path), "old");
  WriteFileAtomic(path, std::string("new\0bytes", 9));
  EXPECT_EQ(Slurp(path), std::string("new\0bytes", 9));
  std::remove(path.c_str());
}

TEST(AtomicFileTest, CommitWithoutTempThrows) {
  const std::string path = TempName("never.txt");
  AtomicOutput out(path);
  EXPECT_THROW(out.Commit(), std::runtime_error);
  EXPECT_FALSE(Exists(path));
}

TEST(AtomicFileTest, WriteIntoMissingDirectoryThrowsAndLeavesNothing) {
  EXPECT_THROW(WriteFileAtomic("/nonexistent_dir_vsl/x.txt", "x"), std::runtime_error);
  EXPECT_FALSE(Exists("/nonexistent_dir_vsl"));
}

TEST(AtomicFileTest, MoveTransfersOwnership) {
  const std::string path = TempName("moved.txt");
  AtomicOutput a(path);
  std::ofstream(a.temp_path()) << "x";
  AtomicOutput b(std::move(a));
  b.Commit();
  EXPECT_EQ(Slurp(path), "x");
  std::remove(path.c_str());
}

TEST(AtomicFileTest, CheckOutputPathWritable) {
  EXPECT_NO_THROW(CheckOutputPathWritable(TempName("ok.h5"), "--out"));
  EXPECT_NO_THROW(CheckOutputPathWritable("relative.h5", "--out"));
  try {
    CheckOutputPathWritable("/nonexistent_dir_vsl/x.h5", "--out");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("--out '/nonexistent_dir_vsl/x.h5'"));
  }
  EXPECT_THROW(CheckOutputPathWritable(::testing::TempDir(), "--out"), InputError);
  EXPECT_THROW(CheckOutputPathWritable("", "--out"), InputError);
}

}  // namespace
}  // namespace vsl::util
