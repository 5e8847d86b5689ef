// Collectives over loopback (ranks as threads of this process), the one-rank identity, and
// the failure messages: a rendezvous that never completes, a rank that reports an error, a
// rank that vanishes. Every wait is bounded by a timeout of a few seconds.
#include "agents/communicator.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <future>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "src/util/input_error.h"
#include "tests/agents/dist_test_util.h"

namespace vsl::agents {
namespace {
using testing::FreePort;
using testing::LoopbackRank;

// Runs body(comm) on `world` ranks, one thread each; returns what each thread threw ("" if
// nothing). The collectives wait at most timeout_s; the rendezvous gets a minute, so that a
// loaded machine that starts a rank's thread late does not fail a test of the collectives.
std::vector<std::string> OnRanks(int world, double timeout_s,
                                 const std::function<void(Communicator&)>& body) {
  const int port = FreePort();
  std::vector<std::future<std::string>> f;
  for (int r = 0; r < world; ++r)
    f.push_back(std::async(std::launch::async, [=] {
      try {
        auto c =
            Communicator::Connect(LoopbackRank(r, world, port), ConnectOptions{timeout_s, 60.0});
        body(*c);
      } catch (const std::exception& e) {
        return std::string(e.what()).empty() ? std::string("?") : std::string(e.what());
      }
      return std::string();
    }));
  std::vector<std::string> out;
  for (auto& x : f) out.push_back(x.get());
  return out;
}

TEST(Communicator, OneRankNeedsNoNetworkAndChangesNothing) {
  DistEnv single;
  auto c = Communicator::Connect(single, ConnectOptions{1.0, 1.0});
  EXPECT_EQ(c->world_size(), 1);
  EXPECT_TRUE(c->root());
  EXPECT_EQ(c->Prefix(), "");
  torch::Tensor t = torch::tensor({1.5f, -2.0f});
  c->AllReduceSum(t);
  EXPECT_TRUE(torch::equal(t, torch::tensor({1.5f, -2.0f})));
  EXPECT_TRUE(torch::equal(c->AllGather(t), t));
  EXPECT_EQ(c->AllGatherBytes("ab"), std::vector<std::string>{"ab"});
  EXPECT_EQ(c->BroadcastBytes("xyz"), "xyz");
  EXPECT_EQ(c->RootDecides([] { return std::string("ok"); }), "ok");
  EXPECT_THROW(c->RootDecides([]() -> std::string { throw InputError("bad"); }), InputError);
  EXPECT_EQ(c->collectives(), 0);
}

TEST(Communicator, CollectivesOnThreeRanks) {
  std::vector<torch::Tensor> sums(3), gathered(3);
  std::vector<std::vector<std::string>> bytes(3);
  std::vector<std::string> bcast(3), decided(3);
  const auto errors = OnRanks(3, 10.0, [&](Communicator& c) {
    const int r = c.rank();
    // Values whose float sum depends on the order: every rank must still get the same bytes.
    torch::Tensor f = torch::tensor({0.1f * (r + 1), 1e8f * (r == 1 ? 1 : -0.5f), 3.0f});
    c.AllReduceSum(f);
    sums[r] = f;
    torch::Tensor i = torch::full({2}, static_cast<int64_t>(r + 1), torch::kInt64);
    c.AllReduceSum(i);
    EXPECT_EQ(i[0].item<int64_t>(), 6);
    gathered[r] = c.AllGather(torch::full({2}, static_cast<double>(r), torch::kFloat64));
    bytes[r] = c.AllGatherBytes(std::string(static_cast<size_t>(r), 'a' + r));  // "", "b", "cc"
    bcast[r] = c.BroadcastBytes(r == 0 ? std::string("\0root\xff", 6) : std::string("ignored"));
    decided[r] = c.RootDecides([&] { return "rank " + std::to_string(c.rank()); });
    EXPECT_THROW(c.RootDecides([]() -> std::string { throw InputError("only rank 0 knows"); }),
                 InputError);
    c.Barrier();
    EXPECT_GT(c.timing("all-reduce").count, 1);
  });
  for (const auto& e : errors) ASSERT_EQ(e, "");
  for (int r = 0; r < 3; ++r) {
    EXPECT_TRUE(torch::equal(sums[r], sums[0]));  // bitwise
    EXPECT_NEAR(sums[r][0].item<float>(), 0.6f, 1e-6f);
    EXPECT_FLOAT_EQ(sums[r][2].item<float>(), 9.0f);
    EXPECT_TRUE(
        torch::equal(gathered[r], torch::tensor({0.0, 0.0, 1.0, 1.0, 2.0, 2.0}, torch::kFloat64)));
    EXPECT_EQ(bytes[r], (std::vector<std::string>{"", "b", "cc"}));
    EXPECT_EQ(bcast[r], std::string("\0root\xff", 6));
    EXPECT_EQ(decided[r], "rank 0");
  }
}

TEST(Communicator, RendezvousThatNeverCompletesNamesTheMissingRank) {
  const int port = FreePort();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    Communicator::Connect(LoopbackRank(0, 3, port), ConnectOptions{300.0, 1.5});
    FAIL() << "rendezvous of 3 ranks completed with one";
  } catch (const DistributedError& e) {
    EXPECT_NE(std::string(e.what()).find("ranks 1, 2 of 3 never joined"), std::string::npos)
        << e.what();
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(s, 10.0);
}

TEST(Communicator, BadTimeoutsNameThemselves) {
  DistEnv single;
  for (const auto& [o, key] :
       std::vector<std::pair<ConnectOptions, std::string>>{{{0.0, 1.0}, "timeout_s"},
                                                           {{1.0, -2.0}, "rendezvous_timeout_s"},
                                                           {{std::nan(""), 1.0}, "timeout_s"}}) {
    try {
      Communicator::Connect(single, o);
      ADD_FAILURE() << key << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(key + " must be positive", 0), 0u) << e.what();
    }
  }
}

TEST(Communicator, UnreachableStoreIsNamed) {
  const int port = FreePort();  // nobody listens there
  try {
    Communicator::Connect(LoopbackRank(1, 2, port), ConnectOptions{300.0, 1.0});
    FAIL() << "connected to a store that does not exist";
  } catch (const DistributedError& e) {
    EXPECT_NE(
        std::string(e.what()).find("rank 1/2: cannot reach the rendezvous store at 127.0.0.1:" +
                                   std::to_string(port)),
        std::string::npos)
        << e.what();
  }
}

TEST(Communicator, RankThatFailsIsNamedWithItsError) {
  const auto errors = OnRanks(2, 20.0, [](Communicator& c) {
    torch::Tensor t = torch::ones({4});
    c.AllReduceSum(t);
    if (c.rank() == 1) {
      c.PublishFailure("rank 1/2: the env exploded", true);
      throw std::runtime_error("rank 1 leaves");  // closes its connections
    }
    const auto t0 = std::chrono::steady_clock::now();
    try {
      c.AllReduceSum(t);
      ADD_FAILURE() << "all-reduce with a departed rank succeeded";
    } catch (const DistributedError& e) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      EXPECT_LT(s, 15.0);  // the closed connection is seen long before the timeout
      throw;
    }
  });
  EXPECT_EQ(errors[1], "rank 1 leaves");
  EXPECT_NE(errors[0].find("rank 0/2: distributed training failed in collective #2 (all-reduce): "
                           "rank 1 failed: rank 1/2: the env exploded"),
            std::string::npos)
      << errors[0];
}

TEST(Communicator, RankThatVanishesIsNamed) {
  const auto errors = OnRanks(2, 20.0, [](Communicator& c) {
    torch::Tensor t = torch::ones({4});
    c.AllReduceSum(t);
    if (c.rank() == 1) throw std::runtime_error("gone");  // no word, heartbeat stops
    c.AllReduceSum(t);
  });
  EXPECT_NE(errors[0].find("rank 1 stopped responding"), std::string::npos) << errors[0];
}

TEST(Communicator, RankThatHangsIsNamedWithinTheTimeout) {
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  double failed_after_s = -1.0;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::seconds(5));
    release.set_value();
  });
  const auto errors = OnRanks(2, 1.5, [&](Communicator& c) {
    torch::Tensor t = torch::ones({4});
    c.AllReduceSum(t);
    if (c.rank() == 1) {
      released.wait();  // alive (heartbeat on) but never reaches the next collective
      return;
    }
    const auto t0 = std::chrono::steady_clock::now();
    try {
      c.AllReduceSum(t);
    } catch (const DistributedError&) {
      failed_after_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      throw;
    }
  });
  stopper.join();
  EXPECT_NE(errors[0].find("rank 1 is alive but has not reached collective #2 (it is at #1)"),
            std::string::npos)
      << errors[0];
  // The 1.5 s timeout, then the diagnosis (a second of heartbeats), not the 5 s hang.
  EXPECT_GT(failed_after_s, 1.4);
  EXPECT_LT(failed_after_s, 6.0);
}

}  // namespace
}  // namespace vsl::agents
