// GAE / n-step returns / truncation bootstrap against hand-computed numbers.
#include "agents/rollout_buffer.h"

#include <gtest/gtest.h>

#include <vector>

namespace vsl::agents {
namespace {

// One env, T = 3, gamma = 0.5, no episode end: deltas and the GAE recursion by hand.
TEST(ComputeGae, HandComputedNoEpisodeEnd) {
  const std::vector<float> r = {1.0f, 2.0f, 3.0f}, v = {0.5f, 1.0f, 1.5f};
  const std::vector<uint8_t> none = {0, 0, 0};
  const std::vector<float> fv = {0, 0, 0}, last = {2.0f};
  std::vector<float> adv(3), ret(3);
  const double g = 0.5, lam = 0.5;
  ComputeGae(3, 1, r.data(), v.data(), none.data(), none.data(), fv.data(), last.data(), g, lam,
             adv.data(), ret.data());
  // delta_2 = 3 + 0.5*2 - 1.5 = 2.5; delta_1 = 2 + 0.5*1.5 - 1 = 1.75; delta_0 = 1 + 0.5 - 0.5 = 1
  // A_2 = 2.5; A_1 = 1.75 + 0.25*2.5 = 2.375; A_0 = 1 + 0.25*2.375 = 1.59375
  EXPECT_FLOAT_EQ(adv[2], 2.5f);
  EXPECT_FLOAT_EQ(adv[1], 2.375f);
  EXPECT_FLOAT_EQ(adv[0], 1.59375f);
  EXPECT_FLOAT_EQ(ret[0], 1.59375f + 0.5f);
  EXPECT_FLOAT_EQ(ret[2], 4.0f);
}

// lambda = 0 gives the TD(0) targets of the paper's Algorithm 1: r + gamma V(s').
TEST(ComputeGae, LambdaZeroIsTdZero) {
  const std::vector<float> r = {1.0f, 2.0f, 3.0f}, v = {0.5f, 1.0f, 1.5f};
  const std::vector<uint8_t> none = {0, 0, 0};
  const std::vector<float> fv = {0, 0, 0}, last = {2.0f};
  std::vector<float> adv(3), ret(3);
  ComputeGae(3, 1, r.data(), v.data(), none.data(), none.data(), fv.data(), last.data(), 0.5, 0.0,
             adv.data(), ret.data());
  EXPECT_FLOAT_EQ(ret[0], 1.0f + 0.5f * 1.0f);
  EXPECT_FLOAT_EQ(ret[1], 2.0f + 0.5f * 1.5f);
  EXPECT_FLOAT_EQ(ret[2], 3.0f + 0.5f * 2.0f);
  EXPECT_FLOAT_EQ(adv[1], 1.75f);
}

// Termination at t=1: no bootstrap there and the recursion is cut; truncation at t=1 in env 1:
// bootstrap from V(final_obs) = 10, also cut. Two envs interleaved (index t*N + i).
TEST(ComputeGae, TerminationAndTruncation) {
  const int T = 3, N = 2;
  // env 0: r = 1, 1, 1; v = 0.2, 0.4, 0.6; terminated at t = 1
  // env 1: r = 2, 2, 2; v = 1, 1, 1;       truncated at t = 1 with V(final_obs) = 10
  const std::vector<float> r = {1, 2, 1, 2, 1, 2};
  const std::vector<float> v = {0.2f, 1, 0.4f, 1, 0.6f, 1};
  const std::vector<uint8_t> term = {0, 0, 1, 0, 0, 0}, trunc = {0, 0, 0, 1, 0, 0};
  const std::vector<float> fv = {0, 0, 0, 10, 0, 0};
  const std::vector<float> last = {3.0f, 4.0f};
  const double g = 0.9, lam = 0.8;
  std::vector<float> adv(6), ret(6);
  ComputeGae(T, N, r.data(), v.data(), term.data(), trunc.data(), fv.data(), last.data(), g, lam,
             adv.data(), ret.data());
  // env 0: t=2: delta = 1 + 0.9*3 - 0.6 = 3.1 -> A = 3.1
  //        t=1: terminated: delta = 1 - 0.4 = 0.6 -> A = 0.6 (cut)
  //        t=0: delta = 1 + 0.9*0.4 - 0.2 = 1.16 -> A = 1.16 + 0.72*0.6 = 1.592
  EXPECT_NEAR(adv[4], 3.1, 1e-6);
  EXPECT_NEAR(adv[2], 0.6, 1e-6);
  EXPECT_NEAR(adv[0], 1.592, 1e-6);
  // env 1: t=2: delta = 2 + 0.9*4 - 1 = 4.6
  //        t=1: truncated: delta = 2 + 0.9*10 - 1 = 10 (cut)
  //        t=0: delta = 2 + 0.9*1 - 1 = 1.9 -> A = 1.9 + 0.72*10 = 9.1
  EXPECT_NEAR(adv[5], 4.6, 1e-6);
  EXPECT_NEAR(adv[3], 10.0, 1e-6);
  EXPECT_NEAR(adv[1], 9.1, 1e-5);
  EXPECT_NEAR(ret[3], 11.0, 1e-5);  // r + gamma V(final_obs) at the truncated step
}

// Hand-computed n-step returns, and lambda = 1 GAE equals them.
TEST(ComputeNStepReturns, HandComputedAndEqualsGaeLambdaOne) {
  const int T = 4, N = 1;
  const std::vector<float> r = {1, 2, 3, 4}, v = {0.1f, 0.2f, 0.3f, 0.4f};
  const std::vector<uint8_t> term = {0, 0, 0, 0}, trunc = {0, 1, 0, 0};
  const std::vector<float> fv = {0, 5, 0, 0}, last = {6.0f};
  const double g = 0.5;
  std::vector<float> ret(4), adv(4), gae_ret(4);
  ComputeNStepReturns(T, N, r.data(), term.data(), trunc.data(), fv.data(), last.data(), g,
                      ret.data());
  // R_3 = 4 + 0.5*6 = 7; R_2 = 3 + 3.5 = 6.5; R_1 (truncated) = 2 + 0.5*5 = 4.5; R_0 = 1 + 2.25
  EXPECT_FLOAT_EQ(ret[3], 7.0f);
  EXPECT_FLOAT_EQ(ret[2], 6.5f);
  EXPECT_FLOAT_EQ(ret[1], 4.5f);
  EXPECT_FLOAT_EQ(ret[0], 3.25f);
  ComputeGae(T, N, r.data(), v.data(), term.data(), trunc.data(), fv.data(), last.data(), g, 1.0,
             adv.data(), gae_ret.data());
  for (int t = 0; t < T; ++t) EXPECT_NEAR(gae_ret[t], ret[t], 1e-6) << t;
}

TEST(RolloutBuffer, StoresStepsAndComputes) {
  RolloutBuffer b(2, 2, 3);
  const std::vector<float> obs0 = {1, 2, 3, 4, 5, 6}, obs1 = {7, 8, 9, 10, 11, 12};
  const std::vector<float> u = {0.1f, -0.1f}, lp = {-1, -2}, v = {0.5f, 0.25f}, r = {1, 1};
  const std::vector<uint8_t> no = {0, 0}, tr = {0, 1};
  const std::vector<float> fv = {99, 3};
  b.Add(obs0.data(), u.data(), lp.data(), v.data(), r.data(), no.data(), no.data(), nullptr);
  EXPECT_FALSE(b.full());
  b.Add(obs1.data(), u.data(), lp.data(), v.data(), r.data(), no.data(), tr.data(), fv.data());
  EXPECT_TRUE(b.full());
  EXPECT_EQ(b.obs()[9], 10.0f);
  EXPECT_EQ(b.final_values()[2], 0.0f);  // only kept where truncated
  EXPECT_EQ(b.final_values()[3], 3.0f);
  const std::vector<float> last = {1.0f, 1.0f};
  b.ComputeReturnsAndAdvantages(last.data(), 1.0, 0.0);
  EXPECT_FLOAT_EQ(b.returns()[3], 1.0f + 3.0f);  // bootstrapped from V(final_obs)
  EXPECT_FLOAT_EQ(b.returns()[2], 1.0f + 1.0f);  // from last_values
  EXPECT_THROW(b.Add(obs0.data(), u.data(), lp.data(), v.data(), r.data(), no.data(), no.data(),
                     nullptr),
               std::logic_error);
  b.Clear();
  EXPECT_THROW(b.ComputeReturnsAndAdvantages(last.data(), 1.0, 0.0), std::logic_error);
}

}  // namespace
}  // namespace vsl::agents
