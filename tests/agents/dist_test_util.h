// Helpers of the distributed tests: a free loopback port, ranks as threads of this process
// (communicator_test.cc), and ranks as processes of the toy worker (tests/agents/worker/)
// with a deadline after which they are killed, so no test can hang.
#ifndef VSL_TESTS_AGENTS_DIST_TEST_UTIL_H_
#define VSL_TESTS_AGENTS_DIST_TEST_UTIL_H_

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "agents/distributed.h"
#include "agents/toy_env.h"
#include "agents/trainer.h"

extern char** environ;

namespace vsl::agents::testing {

// The toy run of the worker (tests/agents/worker/dist_worker.cc): `updates` updates of
// world * envs * 8 steps, checkpoints every 2 updates, evaluations every 3 on 3 episodes (not
// a multiple of 2 ranks: uneven shares).
inline TrainSetup ToyWorkerSetup(const std::string& run_dir, const std::string& algo, int envs,
                                 int updates, int world, double timeout_s) {
  TrainSetup s;
  s.train.algorithm = algo;
  s.train.num_envs = envs;
  s.train.n_steps = 8;
  s.train.minibatches = 2;
  s.train.ppo_epochs = 3;
  s.train.total_steps = static_cast<int64_t>(updates) * world * envs * 8;
  s.train.warmup_updates = 2;
  s.train.lr_schedule = "cosine";
  s.train.ent_coef = 0.01;
  s.train.checkpoint_every_updates = 2;
  s.train.keep_checkpoints = 10;
  s.train.eval_every_updates = 3;
  s.train.eval_episodes = 3;
  s.train.seed = 42;
  s.train.dist_timeout_s = timeout_s;
  // A loaded machine may start a rank's process late: only the collectives get timeout_s.
  s.train.dist_rendezvous_timeout_s = 120.0;
  s.agent.hidden_sizes = {16, 16};
  s.output.run_dir = run_dir;
  s.config_text = "[train]\nalgorithm = \"" + algo + "\"\n";
  s.progress = false;
  return s;
}

inline VecEnvFactory ToyWorkerFactory() {
  ToyEnvOptions eo;
  eo.max_episode_steps = 5;
  eo.terminate_prob = 0.1;
  return [eo](int n, uint64_t, int) {
    ToyEnvOptions e = eo;
    e.num_envs = n;
    return std::make_unique<ToyTrackingVecEnv>(e);
  };
}

// A port that was free a moment ago (bind to port 0 and let it go).
inline int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t len = sizeof(a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

inline DistEnv LoopbackRank(int rank, int world, int port) {
  DistEnv e;
  e.rank = rank;
  e.world_size = world;
  e.local_rank = rank;
  e.master_addr = "127.0.0.1";
  e.master_port = port;
  e.launcher = "env";
  return e;
}

inline std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Proc {
  pid_t pid = -1;
  std::string out;  // file with its stdout and stderr
  int status = -1;
  bool exited = false;
  double seconds = 0.0;  // from start to exit
  int code() const { return WIFEXITED(status) ? WEXITSTATUS(status) : -1; }
  bool killed_by(int sig) const { return WIFSIGNALED(status) && WTERMSIG(status) == sig; }
  std::string output() const { return ReadAll(out); }
};

// Starts `exe args` with extra environment variables; output to out_file.
inline Proc Spawn(const std::string& exe, const std::vector<std::string>& args,
                  const std::map<std::string, std::string>& env, const std::string& out_file) {
  std::vector<std::string> kv;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string s = *e;
    if (env.count(s.substr(0, s.find('='))) == 0) kv.push_back(s);
  }
  for (const auto& [k, v] : env) kv.push_back(k + "=" + v);
  std::vector<char*> envp, argv;
  for (auto& s : kv) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::vector<std::string> a{exe};
  a.insert(a.end(), args.begin(), args.end());
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  Proc p;
  p.out = out_file;
  posix_spawn(&p.pid, exe.c_str(), &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  return p;
}

// Waits for every process until deadline_s from now; kills the rest with SIGKILL and reports
// false for them (their status then says SIGKILL).
inline bool WaitAll(std::vector<Proc>* procs, double deadline_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto deadline = t0 + std::chrono::milliseconds(static_cast<int64_t>(deadline_s * 1000));
  bool all = true;
  for (;;) {
    bool pending = false;
    for (Proc& p : *procs) {
      if (p.exited) continue;
      int st = 0;
      if (::waitpid(p.pid, &st, WNOHANG) == p.pid) {
        p.exited = true;
        p.status = st;
        p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      } else {
        pending = true;
      }
    }
    if (!pending) return all;
    if (std::chrono::steady_clock::now() > deadline) {
      for (Proc& p : *procs)
        if (!p.exited) {
          ::kill(p.pid, SIGKILL);
          ::waitpid(p.pid, &p.status, 0);
          p.exited = true;
          all = false;
        }
      return all;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

#ifdef VSL_DIST_WORKER
// W worker ranks launched as torchrun / mpirun would (rank 0 hosts the store).
inline std::vector<Proc> SpawnRanks(int world, const std::vector<std::string>& args,
                                    const std::string& out_prefix) {
  const int port = FreePort();
  std::vector<Proc> procs;
  for (int r = 0; r < world; ++r)
    procs.push_back(Spawn(VSL_DIST_WORKER, args,
                          {{"RANK", std::to_string(r)},
                           {"WORLD_SIZE", std::to_string(world)},
                           {"LOCAL_RANK", std::to_string(r)},
                           {"MASTER_ADDR", "127.0.0.1"},
                           {"MASTER_PORT", std::to_string(port)}},
                          out_prefix + "." + std::to_string(r) + ".log"));
  return procs;
}
#endif

}  // namespace vsl::agents::testing

#endif  // VSL_TESTS_AGENTS_DIST_TEST_UTIL_H_
