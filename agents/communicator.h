// Collectives of a distributed training run: LibTorch's c10d ProcessGroupGloo over a c10d
// TCPStore rendezvous (agents/distributed.h says where the ranks and the store come from).
// A world of one rank needs no network: every collective is the identity.
//
// Faults. Every collective waits at most ConnectOptions::timeout_s (train.dist_timeout_s), the
// rendezvous at most rendezvous_timeout_s: ranks that start late (a batch scheduler, a loaded
// machine) need not make the collectives' bound longer, as with torchrun's join timeout. A rank
// that fails publishes its error in the store (PublishFailure); a background thread of every rank
// beats a heartbeat there every kHeartbeatPeriodS, with the number of the collective it has
// reached. When a collective fails (a peer's connection closed, or the timeout), the rank reads the
// store and throws a DistributedError that names the culprit: the rank that published an error, the
// rank whose heartbeat stopped (it died or was stopped), or the rank that is alive but behind
// (it hangs outside the collectives). A rendezvous that does not complete names the ranks that
// never joined. When the store itself is gone, its host (rank 0, or the launcher) died.
#ifndef VSL_AGENTS_COMMUNICATOR_H_
#define VSL_AGENTS_COMMUNICATOR_H_

#include <torch/types.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "agents/distributed.h"

namespace vsl::agents {

// A failure of the distributed run (exit code 1); the message names the failing rank.
class DistributedError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ConnectOptions {
  double timeout_s = 300.0;             // the longest wait of one collective
  double rendezvous_timeout_s = 300.0;  // the longest wait for every rank to join
  // std::invalid_argument naming the offending value.
  void Validate() const;
};

class Communicator {
 public:
  static constexpr double kHeartbeatPeriodS = 0.25;

  // Joins the run (rendezvous within o.rendezvous_timeout_s). world_size 1: no network at all.
  static std::unique_ptr<Communicator> Connect(const DistEnv& env, const ConnectOptions& o);
  ~Communicator();
  Communicator(const Communicator&) = delete;
  Communicator& operator=(const Communicator&) = delete;

  int rank() const { return rank_; }
  int world_size() const { return world_; }
  bool root() const { return rank_ == 0; }
  double timeout_s() const { return timeout_s_; }

  // Every rank calls the collectives in the same order. DistributedError on a failure.
  // Sum over ranks, in place (float32, float64 or int64; contiguous). The result is the same
  // bytes on every rank.
  void AllReduceSum(torch::Tensor& t);
  // Equal-shaped tensors of every rank, concatenated along dim 0 in rank order.
  torch::Tensor AllGather(const torch::Tensor& t);
  // Byte strings of any length from every rank, in rank order.
  std::vector<std::string> AllGatherBytes(const std::string& bytes);
  // Rank 0's bytes on every rank.
  std::string BroadcastBytes(const std::string& bytes);
  void Barrier();
  // Rank 0 runs `decide`; its result, or the InputError / error it threw, reaches every rank
  // (the error rethrown with the same message), so all ranks agree on a check only rank 0
  // can make (the run directory lives on rank 0's file system).
  std::string RootDecides(const std::function<std::string()>& decide);

  // Publishes this rank's error for the others' diagnosis (never throws). `primary` = false
  // for an error that only reports another rank's failure.
  void PublishFailure(const std::string& what, bool primary) noexcept;
  // Time spent inside the collectives of one kind ("all-reduce", "all-gather", "broadcast",
  // "barrier"), waits for slower ranks included, and how many ran.
  struct Timing {
    double seconds = 0.0;
    int64_t count = 0;
  };
  Timing timing(const std::string& kind) const;
  int64_t collectives() const { return seq_.load(); }

  // "rank r/W: " for messages in a distributed run, "" for a single process.
  std::string Prefix() const;

 private:
  struct Net;
  Communicator() = default;
  template <typename Fn>
  void Run(const char* what, Fn&& fn);
  [[noreturn]] void Fail(const char* what, const std::string& error);
  std::string Diagnose();

  int rank_ = 0, world_ = 1;
  double timeout_s_ = 300.0;
  std::vector<std::pair<std::string, Timing>> timing_;
  std::atomic<int64_t> seq_{0};
  std::unique_ptr<Net> net_;
};

}  // namespace vsl::agents

#endif  // VSL_AGENTS_COMMUNICATOR_H_
