// Where a rank comes from (torchrun, srun, mpirun variables and their errors) and the local
// launcher of `vsl train --nproc` (a run that completes, a rank killed under it).
#include "agents/distributed.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>

#include "agents/checkpoint.h"
#include "src/util/input_error.h"
#include "tests/agents/dist_test_util.h"

namespace vsl::agents {
namespace {
namespace fs = std::filesystem;

DistEnv Parse(const std::map<std::string, std::string>& vars) {
  return DistEnv::FromLookup([&](const char* name) -> const char* {
    const auto it = vars.find(name);
    return it == vars.end() ? nullptr : it->second.c_str();
  });
}

std::string ParseError(const std::map<std::string, std::string>& vars) {
  try {
    Parse(vars);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(DistEnv, NoVariablesIsASingleProcess) {
  const DistEnv e = Parse({});
  EXPECT_EQ(e.launcher, "single");
  EXPECT_EQ(e.world_size, 1);
  EXPECT_FALSE(e.distributed());
}

TEST(DistEnv, TorchrunWithTheAgentStore) {
  const DistEnv e = Parse({{"RANK", "3"},
                           {"WORLD_SIZE", "8"},
                           {"LOCAL_RANK", "1"},
                           {"MASTER_ADDR", "node7"},
                           {"MASTER_PORT", "29400"},
                           {"TORCHELASTIC_USE_AGENT_STORE", "True"},
                           {"TORCHELASTIC_RESTART_COUNT", "2"}});
  EXPECT_EQ(e.launcher, "torchrun");
  EXPECT_EQ(e.rank, 3);
  EXPECT_EQ(e.world_size, 8);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.master_addr, "node7");
  EXPECT_EQ(e.master_port, 29400);
  EXPECT_TRUE(e.agent_store);
  EXPECT_EQ(e.store_prefix, "/worker/attempt_2");
}

TEST(DistEnv, SlurmAndOpenMpiAndPmi) {
  DistEnv e = Parse({{"SLURM_PROCID", "5"},
                     {"SLURM_NTASKS", "16"},
                     {"SLURM_STEP_NUM_TASKS", "8"},
                     {"SLURM_LOCALID", "1"},
                     {"MASTER_ADDR", "10.0.0.1"},
                     {"MASTER_PORT", "29500"}});
  EXPECT_EQ(e.launcher, "slurm");
  EXPECT_EQ(e.rank, 5);
  EXPECT_EQ(e.world_size, 8);  // the step's tasks, not the allocation's
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_FALSE(e.agent_store);
  EXPECT_EQ(e.store_prefix, "");
  e = Parse({{"OMPI_COMM_WORLD_RANK", "1"},
             {"OMPI_COMM_WORLD_SIZE", "2"},
             {"OMPI_COMM_WORLD_LOCAL_RANK", "1"},
             {"MASTER_ADDR", "127.0.0.1"},
             {"MASTER_PORT", "29500"}});
  EXPECT_EQ(e.launcher, "openmpi");
  EXPECT_EQ(e.rank, 1);
  EXPECT_EQ(e.world_size, 2);
  e = Parse({{"PMI_RANK", "0"}, {"PMI_SIZE", "1"}});
  EXPECT_EQ(e.launcher, "pmi");
  EXPECT_FALSE(e.distributed());  // one rank needs no rendezvous
  // RANK wins over the scheduler's variables (torchrun inside an allocation).
  e = Parse({{"RANK", "1"},
             {"WORLD_SIZE", "2"},
             {"SLURM_PROCID", "0"},
             {"SLURM_NTASKS", "1"},
             {"MASTER_ADDR", "h"},
             {"MASTER_PORT", "1"}});
  EXPECT_EQ(e.launcher, "env");
  EXPECT_EQ(e.rank, 1);
}

TEST(DistEnv, BadVariablesNameThemselves) {
  EXPECT_NE(ParseError({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "1"}})
                .find("MASTER_ADDR is not set"),
            std::string::npos);
  EXPECT_NE(ParseError({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}})
                .find("MASTER_PORT is not set"),
            std::string::npos);
  EXPECT_NE(
      ParseError({{"RANK", "2"}, {"WORLD_SIZE", "2"}}).find("RANK=2 is not below WORLD_SIZE=2"),
      std::string::npos);
  EXPECT_NE(ParseError({{"RANK", "x"}, {"WORLD_SIZE", "2"}}).find("RANK='x'"), std::string::npos);
  EXPECT_NE(ParseError({{"RANK", "0"}}).find("RANK is set but WORLD_SIZE is not"),
            std::string::npos);
  EXPECT_NE(ParseError({{"WORLD_SIZE", "4"}}).find("RANK is not set"), std::string::npos);
  EXPECT_NE(
      ParseError(
          {{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "70000"}})
          .find("MASTER_PORT=70000"),
      std::string::npos);
}

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("vsl_distributed_test_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

TEST(LaunchLocalRanks, TwoRanksTrainToTheEnd) {
  const std::string tmp = TempDir("launch");
  std::vector<testing::Proc> p{testing::Spawn(
      VSL_DIST_WORKER, {"--nproc", "2", "--dir", tmp + "/run", "--updates", "4", "--timeout", "20"},
      {}, tmp + "/out.log")};
  ASSERT_TRUE(testing::WaitAll(&p, 120.0)) << p[0].output();
  EXPECT_EQ(p[0].code(), 0) << p[0].output();
  const std::string out = p[0].output();
  EXPECT_NE(out.find("rank 0: training complete: 4 updates, 128 steps"), std::string::npos) << out;
  EXPECT_NE(out.find("vsl train: rank 1/2 pid"), std::string::npos) << out;
  CheckpointReader r(tmp + "/run/ckpt_4.pt");
  EXPECT_EQ(r.state().env_states.size(), 2u);
  fs::remove_all(tmp);
}

TEST(LaunchLocalRanks, KilledRankEndsTheRunAndIsNamed) {
  const std::string tmp = TempDir("launch_kill");
  std::vector<testing::Proc> p{
      testing::Spawn(VSL_DIST_WORKER,
                     {"--nproc", "2", "--dir", tmp + "/run", "--updates", "8", "--timeout", "20",
                      "--kill-at", "3", "--fault-rank", "1"},
                     {}, tmp + "/out.log")};
  ASSERT_TRUE(testing::WaitAll(&p, 120.0)) << p[0].output();
  const std::string out = p[0].output();
  EXPECT_EQ(p[0].code(), 1) << out;
  EXPECT_NE(out.find("vsl train: rank 1 (pid "), std::string::npos) << out;
  EXPECT_NE(out.find("was killed by signal 9"), std::string::npos) << out;
  // Rank 0 names rank 1 too (from the launcher's report or the stopped heartbeat).
  EXPECT_NE(out.find("rank 0/2: distributed training failed"), std::string::npos) << out;
  EXPECT_NE(out.find("rank 1 "), std::string::npos) << out;
  fs::remove_all(tmp);
}

}  // namespace
}  // namespace vsl::agents
