#include "agents/communicator.h"

#include <sys/prctl.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {

using Clock = std::chrono::steady_clock;

std::vector<uint8_t> ToBytes(const std::string& s) {
  return std::vector<uint8_t>(s.begin(), s.end());
}
std::string FromBytes(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

std::chrono::milliseconds Ms(double s) {
  return std::chrono::milliseconds(static_cast<int64_t>(s * 1000.0 + 0.5));
}

std::string Seconds(double s) {
  std::ostringstream os;
  os << s << " s";
  return os.str();
}

std::string Host() {
  char buf[256] = {0};
  if (::gethostname(buf, sizeof(buf) - 1) != 0) return "?";
  return buf;
}

bool IsLoopback(const std::string& host) {
  return host == "localhost" || host.rfind("127.", 0) == 0 || host == "::1";
}

// The store of one rank: the TCPStore (server on rank 0 unless the launcher hosts it), under
// the launcher's prefix and ours.
c10::intrusive_ptr<c10d::Store> MakeStore(const DistEnv& env, bool server, double timeout_s,
                                          c10::intrusive_ptr<c10d::TCPStore>* tcp_out) {
  c10d::TCPStoreOptions o;
  o.port = static_cast<uint16_t>(env.master_port);
  o.isServer = server;
  o.numWorkers = env.world_size;
  o.waitWorkers = false;
  o.timeout = Ms(timeout_s);
  auto tcp = c10::make_intrusive<c10d::TCPStore>(env.master_addr, o);
  if (tcp_out != nullptr) *tcp_out = tcp;
  c10::intrusive_ptr<c10d::Store> base = tcp;
  if (!env.store_prefix.empty())
    base = c10::make_intrusive<c10d::PrefixStore>(env.store_prefix, base);
  return c10::make_intrusive<c10d::PrefixStore>("vsl", base);
}

std::string JoinRanks(const std::vector<int>& ranks) {
  std::string s;
  for (size_t k = 0; k < ranks.size(); ++k) s += (k ? ", " : "") + std::to_string(ranks[k]);
  return s;
}

}  // namespace

struct Communicator::Net {
  DistEnv env;
  c10::intrusive_ptr<c10d::TCPStore> tcp;  // keeps the server alive on rank 0
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
  // Heartbeat: its own store client, so it never shares a socket with the main thread.
  c10::intrusive_ptr<c10d::Store> hb_store;
  std::thread heartbeat;
  std::mutex mu;
  std::condition_variable cv;
  bool stop = false;
  std::string Where() const { return env.master_addr + ":" + std::to_string(env.master_port); }
};

void ConnectOptions::Validate() const {
  auto positive = [](const char* key, double v) {
    if (!(v > 0.0) || !std::isfinite(v))
      throw std::invalid_argument(std::string(key) + " must be positive and finite, got " +
                                  std::to_string(v));
  };
  positive("timeout_s", timeout_s);
  positive("rendezvous_timeout_s", rendezvous_timeout_s);
}

std::unique_ptr<Communicator> Communicator::Connect(const DistEnv& env, const ConnectOptions& o) {
  o.Validate();
  const double timeout_s = o.timeout_s;
  const double join_s = o.rendezvous_timeout_s;
  std::unique_ptr<Communicator> c(new Communicator());
  c->rank_ = env.rank;
  c->world_ = env.world_size;
  c->timeout_s_ = timeout_s;
  if (env.world_size <= 1) return c;
  // Started by `vsl train --nproc`: die with the launcher instead of training on as an orphan.
  if (const char* pid = std::getenv("VSL_LAUNCHER_PID")) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (std::to_string(::getppid()) != pid) std::_Exit(1);  // the launcher is already gone
  }
  c->net_ = std::make_unique<Net>();
  Net& n = *c->net_;
  n.env = env;
  const std::string me = c->Prefix();
  const bool server = env.rank == 0 && !env.agent_store;
  try {
    // The store's timeout bounds its connect and every get, the Gloo mesh's address exchange
    // included: the rendezvous bound. Collectives are bounded by the group's own timeout.
    n.store = MakeStore(env, server, join_s, &n.tcp);
  } catch (const std::exception& e) {
    throw DistributedError(
        me +
        (server
             ? "cannot host the rendezvous store on port " + std::to_string(env.master_port)
             : "cannot reach the rendezvous store at " + n.Where() + " within " + Seconds(join_s) +
                   " (MASTER_ADDR / MASTER_PORT; is rank 0 or the launcher running?)") +
        ": " + e.what());
  }
  // Rendezvous: every rank signs in; name the ranks that never do.
  const auto deadline = Clock::now() + Ms(join_s);
  try {
    n.store->set("joined/" + std::to_string(env.rank),
                 ToBytes(Host() + " pid " + std::to_string(::getpid())));
    for (;;) {
      std::vector<int> missing;
      for (int r = 0; r < env.world_size; ++r)
        if (!n.store->check({"joined/" + std::to_string(r)})) missing.push_back(r);
      if (missing.empty()) break;
      // A rank that failed before joining (reported by the launcher) ends the wait at once.
      for (int r : missing)
        if (n.store->check({"error/" + std::to_string(r)}))
          throw DistributedError(me + "rendezvous failed: rank " + std::to_string(r) + " failed: " +
                                 FromBytes(n.store->get("error/" + std::to_string(r))).substr(1));
      if (Clock::now() > deadline)
        throw DistributedError(me + "rendezvous timed out after " + Seconds(join_s) + ": rank" +
                               (missing.size() > 1 ? "s " : " ") + JoinRanks(missing) + " of " +
                               std::to_string(env.world_size) + " never joined (store " +
                               n.Where() + ")");
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    auto opts = c10d::ProcessGroupGloo::Options::create(Ms(timeout_s));
    if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"))
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    else if (IsLoopback(env.master_addr))
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    opts->threads = 1;
    n.pg = c10::make_intrusive<c10d::ProcessGroupGloo>(
        c10::make_intrusive<c10d::PrefixStore>("pg", n.store), env.rank, env.world_size, opts);
    n.hb_store = MakeStore(env, false, join_s, nullptr);
  } catch (const DistributedError&) {
    throw;
  } catch (const std::exception& e) {
    throw DistributedError(me + "rendezvous failed (store " + n.Where() + "): " + e.what());
  }
  Communicator* self = c.get();
  n.heartbeat = std::thread([self] {
    Net& net = *self->net_;
    const std::string key = "hb/" + std::to_string(self->rank_);
    std::unique_lock<std::mutex> lock(net.mu);
    for (int64_t beat = 0; !net.stop; ++beat) {
      lock.unlock();
      try {
        net.hb_store->set(key,
                          ToBytes(std::to_string(beat) + " " + std::to_string(self->seq_.load())));
      } catch (const std::exception&) {
        // The store is gone (its host died): the main thread finds out in its next collective.
      }
      lock.lock();
      net.cv.wait_for(lock, Ms(kHeartbeatPeriodS), [&] { return net.stop; });
    }
  });
  return c;
}

Communicator::~Communicator() {
  if (!net_) return;
  {
    std::lock_guard<std::mutex> lock(net_->mu);
    net_->stop = true;
  }
  net_->cv.notify_all();
  if (net_->heartbeat.joinable()) net_->heartbeat.join();
  net_->pg.reset();
  net_->hb_store.reset();
  net_->store.reset();
  net_->tcp.reset();
}

std::string Communicator::Prefix() const {
  return world_ > 1 ? "rank " + std::to_string(rank_) + "/" + std::to_string(world_) + ": " : "";
}

void Communicator::PublishFailure(const std::string& what, bool primary) noexcept {
  if (!net_) return;
  try {
    net_->store->set("error/" + std::to_string(rank_), ToBytes((primary ? "1" : "0") + what));
  } catch (...) {
  }
}

// Reads the store after a failed collective: who published an error, whose heartbeat stopped,
// who is alive but behind. "" when the store shows nothing wrong.
std::string Communicator::Diagnose() {
  Net& n = *net_;
  const int64_t my_seq = seq_.load();
  auto read = [&](const std::string& key, std::string* v) {
    if (!n.store->check({key})) return false;
    *v = FromBytes(n.store->get(key));
    return true;
  };
  std::vector<std::string> hb0(world_), hb1(world_), err(world_);
  std::vector<bool> has_hb0(world_), has_hb1(world_), has_err(world_);
  try {
    for (int r = 0; r < world_; ++r) has_hb0[r] = read("hb/" + std::to_string(r), &hb0[r]);
    // Several beats: a live rank's heartbeat has moved by then.
    std::this_thread::sleep_for(Ms(4 * kHeartbeatPeriodS));
    for (int r = 0; r < world_; ++r) {
      has_hb1[r] = read("hb/" + std::to_string(r), &hb1[r]);
      has_err[r] = read("error/" + std::to_string(r), &err[r]);
    }
  } catch (const std::exception& e) {
    return "the rendezvous store at " + n.Where() + " is gone, so its host (" +
           (n.env.agent_store ? std::string("the launcher") : std::string("rank 0")) + ") died (" +
           e.what() + ")";
  }
  std::vector<std::string> found;
  for (int r = 0; r < world_; ++r) {
    if (r == rank_) continue;
    const std::string who = "rank " + std::to_string(r);
    if (has_err[r] && !err[r].empty() && err[r][0] == '1') {
      found.push_back(who + " failed: " + err[r].substr(1));
    } else if (!has_hb1[r] || (has_hb0[r] && hb0[r] == hb1[r])) {
      found.push_back(who + " stopped responding (no heartbeat for " +
                      Seconds(4 * kHeartbeatPeriodS) + ": the process died or was stopped)");
    } else {
      const int64_t seq = std::strtoll(hb1[r].substr(hb1[r].find(' ') + 1).c_str(), nullptr, 10);
      if (seq < my_seq)
        found.push_back(
            who + " is alive but has not reached collective #" + std::to_string(my_seq) +
            " (it is at #" + std::to_string(seq) +
            "): it hangs outside the collectives or is slower than train.dist_timeout_s");
    }
  }
  std::string s;
  for (size_t k = 0; k < found.size(); ++k) s += (k ? "; " : "") + found[k];
  return s;
}

void Communicator::Fail(const char* what, const std::string& error) {
  const std::string diagnosis = Diagnose();
  std::string msg = Prefix() + "distributed training failed in collective #" +
                    std::to_string(seq_.load()) + " (" + what + "): ";
  msg += diagnosis.empty() ? error : diagnosis + " [gloo: " + error + "]";
  PublishFailure(msg, false);
  throw DistributedError(msg);
}

template <typename Fn>
void Communicator::Run(const char* what, Fn&& fn) {
  ++seq_;
  const auto t0 = Clock::now();
  try {
    fn();
  } catch (const std::exception& e) {
    std::string error = e.what();
    // c10 errors carry a backtrace after the first line; the first line is the news.
    if (const size_t nl = error.find('\n'); nl != std::string::npos) error.resize(nl);
    Fail(what, error);
  }
  const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
  for (auto& [kind, t] : timing_)
    if (kind == what) {
      t.seconds += dt;
      ++t.count;
      return;
    }
  timing_.push_back({what, Timing{dt, 1}});
}

Communicator::Timing Communicator::timing(const std::string& kind) const {
  for (const auto& [k, t] : timing_)
    if (k == kind) return t;
  return Timing{};
}

void Communicator::AllReduceSum(torch::Tensor& t) {
  if (world_ == 1) return;
  Run("all-reduce", [&] {
    std::vector<at::Tensor> v{t};
    net_->pg->allreduce(v)->wait();
  });
}

torch::Tensor Communicator::AllGather(const torch::Tensor& t) {
  if (world_ == 1) return t;
  std::vector<std::vector<at::Tensor>> out(1);
  for (int r = 0; r < world_; ++r) out[0].push_back(torch::empty_like(t));
  Run("all-gather", [&] {
    std::vector<at::Tensor> in{t.contiguous()};
    net_->pg->allgather(out, in)->wait();
  });
  return torch::cat(out[0], 0);
}

std::vector<std::string> Communicator::AllGatherBytes(const std::string& bytes) {
  if (world_ == 1) return {bytes};
  const torch::Tensor sizes =
      AllGather(torch::full({1}, static_cast<int64_t>(bytes.size()), torch::kInt64));
  const int64_t max = sizes.max().item<int64_t>();
  torch::Tensor mine = torch::zeros({std::max<int64_t>(1, max)}, torch::kUInt8);
  if (!bytes.empty()) std::memcpy(mine.data_ptr<uint8_t>(), bytes.data(), bytes.size());
  const torch::Tensor all = AllGather(mine).contiguous();
  std::vector<std::string> out(world_);
  const auto* p = reinterpret_cast<const char*>(all.data_ptr<uint8_t>());
  for (int r = 0; r < world_; ++r)
    out[r].assign(p + r * std::max<int64_t>(1, max), static_cast<size_t>(sizes[r].item<int64_t>()));
  return out;
}

std::string Communicator::BroadcastBytes(const std::string& bytes) {
  if (world_ == 1) return bytes;
  std::vector<at::Tensor> size{torch::full({1}, static_cast<int64_t>(bytes.size()), torch::kInt64)};
  Run("broadcast", [&] { net_->pg->broadcast(size)->wait(); });
  const int64_t n = size[0].item<int64_t>();
  std::vector<at::Tensor> data{torch::zeros({std::max<int64_t>(1, n)}, torch::kUInt8)};
  if (rank_ == 0 && n > 0) std::memcpy(data[0].data_ptr<uint8_t>(), bytes.data(), bytes.size());
  Run("broadcast", [&] { net_->pg->broadcast(data)->wait(); });
  return std::string(reinterpret_cast<const char*>(data[0].data_ptr<uint8_t>()),
                     static_cast<size_t>(n));
}

void Communicator::Barrier() {
  if (world_ == 1) return;
  Run("barrier", [&] { net_->pg->barrier()->wait(); });
}

std::string Communicator::RootDecides(const std::function<std::string()>& decide) {
  if (world_ == 1) return decide();
  // Payload: one status byte ('0' result, '2' InputError, '1' other error), then the text.
  std::string payload;
  if (rank_ == 0) {
    try {
      payload = "0" + decide();
    } catch (const InputError& e) {
      payload = std::string("2") + e.what();
    } catch (const std::exception& e) {
      payload = std::string("1") + e.what();
    }
  }
  payload = BroadcastBytes(payload);
  const std::string text = payload.substr(1);
  if (payload[0] == '2') throw InputError(text);
  if (payload[0] == '1') throw std::runtime_error(text);
  return text;
}

}  // namespace vsl::agents
