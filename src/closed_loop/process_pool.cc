#include "src/closed_loop/process_pool.h"

#include <fcntl.h>
#include <spawn.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

extern char** environ;

namespace vsl::closed_loop {

bool ChildJob::ok() const { return WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == 0; }

std::string ChildJob::Log() const {
  std::ifstream f(log_path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string SelfExecutable() { return std::filesystem::read_symlink("/proc/self/exe").string(); }

void RunProcessPool(std::vector<ChildJob>* jobs, int parallel,
                    const std::function<void(const ChildJob&)>& on_done) {
  if (parallel < 1) parallel = 1;
  std::size_t next = 0, running = 0;
  std::map<pid_t, ChildJob*> live;
  auto spawn = [&](ChildJob& j) {
    std::vector<char*> av;
    for (auto& a : j.argv) av.push_back(a.data());
    av.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, j.log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, j.argv[0].c_str(), &fa, nullptr, av.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0)
      throw std::runtime_error("cannot start a child run: " + std::string(std::strerror(rc)));
    live[pid] = &j;
    ++running;
  };
  while (next < jobs->size() || running > 0) {
    while (running < static_cast<std::size_t>(parallel) && next < jobs->size())
      spawn((*jobs)[next++]);
    int st = 0;
    const pid_t pid = ::waitpid(-1, &st, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("waitpid failed: " + std::string(std::strerror(errno)));
    }
    auto it = live.find(pid);
    if (it == live.end()) continue;
    ChildJob& j = *it->second;
    live.erase(it);
    --running;
    j.wait_status = st;
    if (on_done) on_done(j);
  }
}

ScratchDir::ScratchDir(const std::string& prefix) {
  const char* base = std::getenv("TMPDIR");
  std::string tmpl = std::string(base && *base ? base : "/tmp") + "/" + prefix + "_XXXXXX";
  if (::mkdtemp(tmpl.data()) == nullptr)
    throw std::runtime_error("cannot create a temporary directory in " + tmpl);
  path_ = tmpl;
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

}  // namespace vsl::closed_loop
