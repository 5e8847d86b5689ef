#include "agents/distributed.h"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "src/util/input_error.h"

extern char** environ;

namespace vsl::agents {
namespace {

// A non-negative integer environment variable; InputError naming it otherwise.
int ParseCount(const char* name, const char* v, int lo) {
  char* end = nullptr;
  errno = 0;
  const long x = std::strtol(v, &end, 10);
  if (end == v || *end != '\0' || errno != 0 || x < lo || x > 1000000)
    throw InputError(std::string("environment variable ") + name + "='" + v +
                     "': expected an integer >= " + std::to_string(lo));
  return static_cast<int>(x);
}

}  // namespace

DistEnv DistEnv::FromLookup(const std::function<const char*(const char*)>& get) {
  DistEnv e;
  struct Family {
    const char *launcher, *rank, *size, *local;
  };
  // srun sets SLURM_STEP_NUM_TASKS for the step; SLURM_NTASKS is the allocation's.
  const char* slurm_size = get("SLURM_STEP_NUM_TASKS") ? "SLURM_STEP_NUM_TASKS" : "SLURM_NTASKS";
  const Family families[] = {
      {"env", "RANK", "WORLD_SIZE", "LOCAL_RANK"},
      {"slurm", "SLURM_PROCID", slurm_size, "SLURM_LOCALID"},
      {"openmpi", "OMPI_COMM_WORLD_RANK", "OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_LOCAL_RANK"},
      {"pmi", "PMI_RANK", "PMI_SIZE", "MPI_LOCALRANKID"},
  };
  const Family* f = nullptr;
  for (const Family& c : families)
    if (get(c.rank) != nullptr) {
      f = &c;
      break;
    }
  if (f == nullptr) {
    if (const char* w = get("WORLD_SIZE"); w != nullptr && ParseCount("WORLD_SIZE", w, 1) > 1)
      throw InputError("environment variable WORLD_SIZE=" + std::string(w) +
                       " but RANK is not set");
    e.launcher = "single";
    return e;
  }
  const char* size = get(f->size);
  if (size == nullptr)
    throw InputError(std::string("environment variable ") + f->rank + " is set but " + f->size +
                     " is not");
  e.world_size = ParseCount(f->size, size, 1);
  e.rank = ParseCount(f->rank, get(f->rank), 0);
  if (e.rank >= e.world_size)
    throw InputError(std::string("environment variable ") + f->rank + "=" + std::to_string(e.rank) +
                     " is not below " + f->size + "=" + std::to_string(e.world_size));
  if (const char* l = get(f->local)) e.local_rank = ParseCount(f->local, l, 0);
  const char* agent = get("TORCHELASTIC_USE_AGENT_STORE");
  e.agent_store = agent != nullptr && std::string(agent) == "True";
  e.launcher = e.agent_store ? "torchrun" : f->launcher;
  if (e.world_size == 1) return e;
  const char* addr = get("MASTER_ADDR");
  const char* port = get("MASTER_PORT");
  if (addr == nullptr || *addr == '\0')
    throw InputError("environment variable MASTER_ADDR is not set: a run of WORLD_SIZE " +
                     std::to_string(e.world_size) +
                     " needs the rendezvous host (rank 0's address)");
  if (port == nullptr)
    throw InputError("environment variable MASTER_PORT is not set: a run of WORLD_SIZE " +
                     std::to_string(e.world_size) + " needs the rendezvous port");
  e.master_addr = addr;
  e.master_port = ParseCount("MASTER_PORT", port, 1);
  if (e.master_port > 65535)
    throw InputError("environment variable MASTER_PORT=" + std::string(port) + ": not a port");
  if (e.agent_store) {
    const char* attempt = get("TORCHELASTIC_RESTART_COUNT");
    e.store_prefix =
        "/worker/attempt_" +
        std::to_string(attempt ? ParseCount("TORCHELASTIC_RESTART_COUNT", attempt, 0) : 0);
  }
  return e;
}

DistEnv DistEnv::FromEnvironment() {
  return FromLookup([](const char* name) -> const char* { return std::getenv(name); });
}

// ---------------------------------------------------------------------------------------
// The launcher of `vsl train --nproc N`.
namespace {
volatile sig_atomic_t g_forward_signal = 0;
void OnLauncherSignal(int sig) { g_forward_signal = sig; }

std::vector<uint8_t> ToBytes(const std::string& s) {
  return std::vector<uint8_t>(s.begin(), s.end());
}

std::string Describe(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status))
    return "was killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
           strsignal(WTERMSIG(status)) + ")";
  return "stopped";
}
}  // namespace

int LaunchLocalRanks(int nproc, const std::vector<std::string>& child_args, double timeout_s) {
  // The store outlives every rank, as torchrun's agent store does, so a rank that dies can
  // still be named by the others.
  c10d::TCPStoreOptions so;
  so.port = 0;  // ephemeral
  so.isServer = true;
  so.numWorkers = nproc;
  so.waitWorkers = false;
  so.timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
  auto tcp = c10::make_intrusive<c10d::TCPStore>("127.0.0.1", so);
  const std::string port = std::to_string(tcp->getPort());
  // The ranks' view of it (agents/communicator.cc): where the launcher reports a rank's death.
  const auto store = c10::make_intrusive<c10d::PrefixStore>(
      "vsl", c10::make_intrusive<c10d::PrefixStore>("/worker/attempt_0", tcp));

  std::vector<std::string> base_env;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string kv = *e;
    const std::string key = kv.substr(0, kv.find('='));
    static const char* kOurs[] = {"RANK",
                                  "WORLD_SIZE",
                                  "LOCAL_RANK",
                                  "LOCAL_WORLD_SIZE",
                                  "GROUP_RANK",
                                  "MASTER_ADDR",
                                  "MASTER_PORT",
                                  "TORCHELASTIC_USE_AGENT_STORE",
                                  "TORCHELASTIC_RESTART_COUNT",
                                  "VSL_LAUNCHER_PID"};
    bool ours = false;
    for (const char* k : kOurs) ours |= key == k;
    if (!ours) base_env.push_back(kv);
  }
  struct sigaction sa;
  std::memset(&sa, 0, sizeof(sa));
  sa.sa_handler = OnLauncherSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  std::vector<pid_t> pids(nproc, -1);
  std::vector<int> status(nproc, 0);
  std::vector<bool> done(nproc, false);
  pid_t group = 0;
  for (int r = 0; r < nproc; ++r) {
    std::vector<std::string> env = base_env;
    env.push_back("RANK=" + std::to_string(r));
    env.push_back("LOCAL_RANK=" + std::to_string(r));
    env.push_back("WORLD_SIZE=" + std::to_string(nproc));
    env.push_back("LOCAL_WORLD_SIZE=" + std::to_string(nproc));
    env.push_back("GROUP_RANK=0");
    env.push_back("MASTER_ADDR=127.0.0.1");
    env.push_back("MASTER_PORT=" + port);
    env.push_back("TORCHELASTIC_USE_AGENT_STORE=True");
    env.push_back("TORCHELASTIC_RESTART_COUNT=0");
    env.push_back("VSL_LAUNCHER_PID=" + std::to_string(::getpid()));
    std::vector<char*> envp, argv;
    for (auto& s : env) envp.push_back(s.data());
    envp.push_back(nullptr);
    std::vector<std::string> args = child_args;
    for (auto& s : args) argv.push_back(s.data());
    argv.push_back(nullptr);
    // The ranks form one process group of their own: the launcher forwards each terminal
    // signal once (a second Ctrl-C then kills, as in a single-process run).
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, group);
    pid_t pid = -1;
    const int rc = posix_spawn(&pid, "/proc/self/exe", nullptr, &attr, argv.data(), envp.data());
    posix_spawnattr_destroy(&attr);
    if (rc != 0) {
      std::fprintf(stderr, "vsl train: cannot start rank %d: %s\n", r, std::strerror(rc));
      if (group != 0) ::kill(-group, SIGKILL);
      for (int k = 0; k < r; ++k) ::waitpid(pids[k], nullptr, 0);
      return 1;
    }
    if (group == 0) group = pid;
    pids[r] = pid;
    std::fprintf(stderr, "vsl train: rank %d/%d pid %d\n", r, nproc, static_cast<int>(pid));
  }
  std::fflush(stderr);

  int first_failed = -1, exit_code = 0, remaining = nproc;
  auto failed_at = std::chrono::steady_clock::now();
  bool killed = false;
  const auto grace = std::chrono::milliseconds(static_cast<int64_t>((timeout_s + 10.0) * 1000));
  while (remaining > 0) {
    if (const int sig = g_forward_signal) {
      g_forward_signal = 0;
      ::kill(-group, sig);
    }
    int st = 0;
    const pid_t pid = ::waitpid(-group, &st, WNOHANG);
    if (pid > 0) {
      for (int r = 0; r < nproc; ++r)
        if (pids[r] == pid) {
          done[r] = true;
          status[r] = st;
          --remaining;
          const bool ok = WIFEXITED(st) && WEXITSTATUS(st) == 0;
          if (!ok && first_failed < 0) {
            first_failed = r;
            exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 1;
            failed_at = std::chrono::steady_clock::now();
            std::fprintf(stderr, "vsl train: rank %d (pid %d) %s\n", r, static_cast<int>(pid),
                         Describe(st).c_str());
            std::fflush(stderr);
          }
          // Tell the others how it ended, unless it said so itself.
          const std::string key = "error/" + std::to_string(r);
          if (!ok && !store->check({key}))
            store->set(key, ToBytes("1rank " + std::to_string(r) + " (pid " + std::to_string(pid) +
                                    ") " + Describe(st) + ", said the launcher"));
        }
      continue;
    }
    if (pid < 0 && errno != EINTR) break;
    if (first_failed >= 0 && !killed && std::chrono::steady_clock::now() - failed_at > grace) {
      for (int r = 0; r < nproc; ++r)
        if (!done[r])
          std::fprintf(stderr,
                       "vsl train: rank %d did not stop within %.0f s of rank %d's failure; "
                       "killing it\n",
                       r, timeout_s + 10.0, first_failed);
      ::kill(-group, SIGKILL);
      killed = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
  return exit_code;
}

}  // namespace vsl::agents
