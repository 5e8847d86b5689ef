// One rank of a distributed training run on the toy env, for the multi-process tests of
// tests/agents (trainer_test.cc, distributed_test.cc). Ranks come from the environment
// (RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT), as under torchrun or mpirun, or from
// --nproc N (agents::LaunchLocalRanks, as `vsl train --nproc`).
//   --dir D --algo ppo|a2c --envs E --updates U [--resume] [--timeout S] [--nproc N]
//   [--digest-log FILE]        appends "update digest" to FILE.<rank> after every update
//   [--kill-at U --fault-rank R]   rank R SIGKILLs itself after update U
//   [--hang-at U --fault-rank R]   rank R stops calling collectives after update U
//   [--stop-at U --fault-rank R]   rank R alone asks for a stop after update U
// Exit codes as `vsl train`: 0 done or stopped, 2 bad input, 1 failure.
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "agents/distributed.h"
#include "agents/trainer.h"
#include "src/util/input_error.h"
#include "tests/agents/dist_test_util.h"

namespace {

int Run(int argc, char** argv) {
  using namespace vsl::agents;
  std::string dir, algo = "ppo", digest_log;
  int envs = 2, updates = 6, nproc = 1, kill_at = -1, hang_at = -1, stop_at = -1, fault_rank = 1;
  double timeout_s = 20.0;
  bool resume = false;
  std::vector<std::string> child{argv[0]};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw vsl::InputError(a + " needs a value");
      return argv[++i];
    };
    if (a == "--nproc") {
      nproc = std::stoi(next());
      continue;
    }
    child.push_back(a);
    if (a == "--dir")
      dir = next();
    else if (a == "--algo")
      algo = next();
    else if (a == "--envs")
      envs = std::stoi(next());
    else if (a == "--updates")
      updates = std::stoi(next());
    else if (a == "--timeout")
      timeout_s = std::stod(next());
    else if (a == "--digest-log")
      digest_log = next();
    else if (a == "--kill-at")
      kill_at = std::stoi(next());
    else if (a == "--hang-at")
      hang_at = std::stoi(next());
    else if (a == "--stop-at")
      stop_at = std::stoi(next());
    else if (a == "--fault-rank")
      fault_rank = std::stoi(next());
    else if (a == "--resume")
      resume = true;
    else
      throw vsl::InputError("unknown argument " + a);
    if (a != "--resume") child.push_back(argv[i]);
  }
  if (nproc > 1) return LaunchLocalRanks(nproc, child, timeout_s);

  const DistEnv dist = DistEnv::FromEnvironment();
  TrainSetup s = testing::ToyWorkerSetup(dir, algo, envs, updates, dist.world_size, timeout_s);
  s.dist = dist;
  Trainer t(s, testing::ToyWorkerFactory());
  const int rank = t.rank();
  t.set_update_callback([&](int64_t update) {
    if (!digest_log.empty()) {
      std::ofstream f(digest_log + "." + std::to_string(rank), std::ios::app);
      f << update << ' ' << t.ParameterDigest() << '\n';
    }
    if (rank != fault_rank) return;
    if (update == kill_at) std::raise(SIGKILL);
    if (update == stop_at) RequestStop();
    if (update == hang_at)
      for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
  });
  const TrainOutcome out = t.Run(resume);
  std::printf("rank %d: %s\n", rank, out.message.c_str());
  return out.exit_code();
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const vsl::InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "failure: %s\n", e.what());
    return 1;
  }
}
