// Runs child processes of this binary a few at a time. libsumo runs one simulation per
// process, so several closed-loop runs (controllers x seeds) are child processes, each
// with its output in a log file; the parent collects their results.
#ifndef VSL_SRC_CLOSED_LOOP_PROCESS_POOL_H_
#define VSL_SRC_CLOSED_LOOP_PROCESS_POOL_H_

#include <functional>
#include <string>
#include <vector>

namespace vsl::closed_loop {

struct ChildJob {
  std::vector<std::string> argv;  // argv[0] is the program (e.g. SelfExecutable())
  std::string log_path;           // stdout goes here (stderr stays the parent's)
  int wait_status = 0;            // waitpid status once done
  bool ok() const;                // exited with status 0
  std::string Log() const;        // the log file's content ("" if unreadable)
};

// Starts every job, at most `parallel` (>= 1) at a time, and waits for all; on_done runs in
// the parent as each finishes. std::runtime_error when a child cannot be started.
void RunProcessPool(std::vector<ChildJob>* jobs, int parallel,
                    const std::function<void(const ChildJob&)>& on_done);

// /proc/self/exe.
std::string SelfExecutable();

// A scratch directory under $TMPDIR (or /tmp), removed with the object.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& prefix = "vsl");
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace vsl::closed_loop

#endif  // VSL_SRC_CLOSED_LOOP_PROCESS_POOL_H_
