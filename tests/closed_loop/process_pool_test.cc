#include "src/closed_loop/process_pool.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace vsl::closed_loop {
namespace {

closed_loop::ChildJob Sh(const std::string& script, const std::string& log) {
  ChildJob j;
  j.argv = {"/bin/sh", "-c", script};
  j.log_path = log;
  return j;
}

TEST(ProcessPool, RunsEveryJobAndReportsEachExitStatus) {
  ScratchDir dir("vsl_pool_test");
  std::vector<ChildJob> jobs;
  for (int k = 0; k < 5; ++k)
    jobs.push_back(Sh("echo job" + std::to_string(k) + "; exit " + std::to_string(k == 3 ? 7 : 0),
                      dir.path() + "/j" + std::to_string(k) + ".log"));
  std::set<std::string> seen;
  RunProcessPool(&jobs, 2, [&](const ChildJob& j) { seen.insert(j.log_path); });
  EXPECT_EQ(seen.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(jobs[k].ok(), k != 3) << k;
    EXPECT_EQ(jobs[k].Log(), "job" + std::to_string(k) + "\n");
  }
}

TEST(ProcessPool, NeverRunsMoreThanParallelAtOnce) {
  ScratchDir dir("vsl_pool_test");
  // Each job holds a lock directory while it runs; a second concurrent holder would fail
  // (mkdir is atomic), so with parallel = 1 every job succeeds.
  const std::string lock = dir.path() + "/lock";
  std::vector<ChildJob> jobs;
  for (int k = 0; k < 4; ++k)
    jobs.push_back(Sh("mkdir " + lock + " || exit 3; sleep 0.05; rmdir " + lock,
                      dir.path() + "/l" + std::to_string(k) + ".log"));
  RunProcessPool(&jobs, 1, nullptr);
  for (const ChildJob& j : jobs) EXPECT_TRUE(j.ok());
}

TEST(ProcessPool, AProgramThatCannotStartIsAnError) {
  ScratchDir dir("vsl_pool_test");
  std::vector<ChildJob> jobs(1);
  jobs[0].argv = {dir.path() + "/no_such_program"};
  jobs[0].log_path = dir.path() + "/x.log";
  // posix_spawn either fails at once or the child exits with 127: never a silent success.
  try {
    RunProcessPool(&jobs, 1, nullptr);
    EXPECT_FALSE(jobs[0].ok());
  } catch (const std::runtime_error&) {
  }
}

TEST(ScratchDir, IsRemovedWithItsContent) {
  std::string path;
  {
    ScratchDir d("vsl_scratch_test");
    path = d.path();
    std::filesystem::create_directories(path + "/a/b");
    EXPECT_TRUE(std::filesystem::is_directory(path));
  }
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace vsl::closed_loop
