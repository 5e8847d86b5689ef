// Checkpoint round trip (weights, normalizer, Adam state, RNG states, counters) and errors.
#include "agents/checkpoint.h"

#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "src/util/input_error.h"

namespace vsl::agents {
namespace {
namespace fs = std::filesystem;

TEST(Checkpoint, RoundTripRestoresEverything) {
  const std::string path = (fs::temp_directory_path() / "vsl_ckpt_test.pt").string();
  torch::manual_seed(0);
  PolicyArch arch;
  arch.obs_dim = 3;
  arch.action_low = 0.02;
  arch.action_high = 0.12;
  arch.obs_positions_m = {-900, -600, -300};
  arch.options.hidden_sizes = {8};
  arch.options.activation = "relu";
  arch.options.shared_trunk = true;
  ActorCritic p(arch.obs_dim, arch.action_low, arch.action_high, arch.options);
  p->UpdateObsStats(torch::randn({10, 3}) * 7 + 3);
  torch::optim::Adam opt(p->parameters(), torch::optim::AdamOptions(1e-3));
  // Take two Adam steps so the moments are non-trivial.
  for (int k = 0; k < 2; ++k) {
    opt.zero_grad();
    p->Value(torch::randn({5, 3})).pow(2).mean().backward();
    opt.step();
  }
  at::Generator gen = at::detail::createCPUGenerator(9);
  TrainingState st;
  st.update = 12;
  st.steps = 3456;
  st.episodes = 78;
  st.wall_s = 1.5;
  st.obs = {1.f, 2.f, 3.f};
  st.ep_return = {0.25};
  st.ep_length = {4};
  st.recent_returns = {-1.0, -2.0};
  st.best_eval_return = -0.5;
  st.best_update = 9;
  st.env_states = {std::string("\0\1\2binary\xff", 10), std::string("rank 1")};
  st.sample_rng_state = gen.get_state();
  st.default_rng_state = at::detail::getDefaultCPUGenerator().get_state();
  st.config_text = "[train]\nseed = 1\n";
  WriteCheckpoint(path, arch, *p, &opt, st);
  EXPECT_FALSE(fs::exists(path + ".tmp"));

  CheckpointReader r(path);
  EXPECT_EQ(r.arch().obs_dim, 3);
  EXPECT_EQ(r.arch().obs_positions_m, arch.obs_positions_m);
  EXPECT_EQ(r.arch().options.hidden_sizes, arch.options.hidden_sizes);
  EXPECT_EQ(r.arch().options.activation, "relu");
  EXPECT_TRUE(r.arch().options.shared_trunk);
  EXPECT_EQ(r.state().update, 12);
  EXPECT_EQ(r.state().steps, 3456);
  EXPECT_EQ(r.state().episodes, 78);
  EXPECT_EQ(r.state().obs, st.obs);
  EXPECT_EQ(r.state().ep_return, st.ep_return);
  EXPECT_EQ(r.state().ep_length, st.ep_length);
  EXPECT_EQ(r.state().recent_returns, st.recent_returns);
  EXPECT_EQ(r.state().env_states, st.env_states);
  EXPECT_EQ(r.state().best_update, 9);
  EXPECT_EQ(r.state().config_text, st.config_text);
  ActorCritic q = r.MakePolicy();
  for (const auto& kv : p->named_parameters())
    EXPECT_TRUE(torch::equal(kv.value(), q->named_parameters()[kv.key()])) << kv.key();
  for (const auto& kv : p->named_buffers())
    EXPECT_TRUE(torch::equal(kv.value(), q->named_buffers()[kv.key()])) << kv.key();
  // The restored generator continues the same stream.
  at::Generator g2 = at::detail::createCPUGenerator(0);
  g2.set_state(r.state().sample_rng_state);
  EXPECT_TRUE(torch::equal(torch::randn({4}, gen), torch::randn({4}, g2)));
  // The restored Adam takes the same next step.
  torch::optim::Adam opt2(q->parameters(), torch::optim::AdamOptions(1e-3));
  r.LoadOptimizer(opt2);
  const torch::Tensor x = torch::randn({5, 3});
  for (auto* pair : {&opt, &opt2}) {
    ActorCritic& net = pair == &opt ? p : q;
    pair->zero_grad();
    net->Value(x).pow(2).mean().backward();
    pair->step();
  }
  for (const auto& kv : p->named_parameters())
    EXPECT_TRUE(torch::equal(kv.value(), q->named_parameters()[kv.key()])) << kv.key();
  fs::remove(path);
}

TEST(Checkpoint, MissingOrForeignFilesAreInputErrors) {
  EXPECT_THROW(CheckpointReader("/nonexistent/ckpt.pt"), InputError);
  const std::string path = (fs::temp_directory_path() / "vsl_ckpt_garbage.pt").string();
  {
    std::ofstream f(path);
    f << "not a checkpoint";
  }
  EXPECT_THROW(CheckpointReader{path}, InputError);
  // A valid torch archive that is not a vsl checkpoint.
  torch::serialize::OutputArchive a;
  a.write("x", torch::ones({1}));
  a.save_to(path);
  EXPECT_THROW(CheckpointReader{path}, InputError);
  fs::remove(path);
}

}  // namespace
}  // namespace vsl::agents
