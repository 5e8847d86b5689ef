// [tse.model] / [tse.train] read through their one key list (config_fields.h): defaults,
// overrides, and every bound's message as before the list (file, line, key and rule).
#include "agents/tse/options.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "src/util/input_error.h"
#include "tests/util/error_of.h"

namespace vsl::agents {
namespace {

std::string ErrorOf(const std::string& text) {
  const io::Config c = io::Config::FromString(text, "t.toml");
  return test::ErrorOf([&] {
    TseModelOptions::FromConfig(c.root().GetTable("tse"));
    TseTrainOptions::FromConfig(c.root().GetTable("tse"));
  });
}

TEST(TseOptions, DefaultsAndOverrides) {
  const io::Config c = io::Config::FromString(
      "[tse.model]\nd_model = 16\nheads = 2\n[tse.train]\nlr_schedule = \"cosine\"\nseed = 7\n",
      "t.toml");
  const TseModelOptions m = TseModelOptions::FromConfig(c.root().GetTable("tse"));
  const TseTrainOptions t = TseTrainOptions::FromConfig(c.root().GetTable("tse"));
  EXPECT_EQ(m.d_model, 16);
  EXPECT_EQ(m.heads, 2);
  EXPECT_EQ(m.layers, TseModelOptions().layers);
  EXPECT_EQ(t.lr_schedule, "cosine");
  EXPECT_EQ(t.seed, 7u);
  EXPECT_EQ(t.epochs, TseTrainOptions().epochs);
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
  EXPECT_EQ(TseModelOptions::FromConfig(std::nullopt).d_model, TseModelOptions().d_model);
}

// The messages of e8a7d84's hand-written Validate(), key by key.
TEST(TseOptions, EveryBoundNamesFileLineKeyAndRule) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[tse.model]\nd_model = 0\n", "d_model': must be in [1, 1024]"},
      {"[tse.model]\nheads = 3\n", "heads': must be >= 1 and divide tse.model.d_model"},
      {"[tse.model]\nlayers = 17\n", "layers': must be in [0, 16]"},
      {"[tse.model]\nffn_dim = 0\n", "ffn_dim': must be in [1, 8192]"},
      {"[tse.model]\ndropout = 1.0\n", "dropout': must lie in [0, 1)"},
      {"[tse.model]\nneighbor_segments = 9\n", "neighbor_segments': must be in [0, 8]"},
      {"[tse.model]\nthreshold = 0.0\n", "threshold': must lie in (0, 1)"},
      {"[tse.train]\nepochs = 0\n", "epochs': must be in [1, 100000]"},
      {"[tse.train]\nbatch_size = 70000\n", "batch_size': must be in [1, 65536]"},
      {"[tse.train]\nlearning_rate = 0.0\n", "learning_rate': must be finite and > 0"},
      {"[tse.train]\nwarmup_steps = -1\n", "warmup_steps': must be >= 0"},
      {"[tse.train]\nlr_schedule = \"step\"\n",
       "lr_schedule': must be \"inverse_sqrt\", \"cosine\" or \"constant\", got \"step\""},
      {"[tse.train]\nlr_final_fraction = 1.5\n", "lr_final_fraction': must lie in [0, 1]"},
      {"[tse.train]\nadam_beta1 = 1.0\n", "adam_beta1': must lie in [0, 1)"},
      {"[tse.train]\nadam_beta2 = -0.1\n", "adam_beta2': must lie in [0, 1)"},
      {"[tse.train]\nadam_eps = 0.0\n", "adam_eps': must be > 0"},
      {"[tse.train]\nweight_decay = -1.0\n", "weight_decay': must be >= 0"},
      {"[tse.train]\npos_weight = 0.0\n", "pos_weight': must be > 0"},
      {"[tse.train]\nmax_grad_norm = -1.0\n", "max_grad_norm': must be >= 0"},
      {"[tse.train]\nval_fraction = 1.0\n", "val_fraction': must lie in (0, 1)"},
      {"[tse.train]\nseed = -1\n", "seed': must be >= 0"},
      {"[tse.train]\nthreads = 0\n", "threads': must be in [1, 256]"},
      {"[tse.train]\ncheckpoint_every_epochs = -1\n", "checkpoint_every_epochs': must be >= 0"},
      {"[tse.train]\nkeep_checkpoints = 0\n", "keep_checkpoints': must be >= 1"},
  };
  for (const auto& [text, rule] : cases) {
    const std::string table = text.substr(1, text.find(']') - 1);
    EXPECT_EQ(ErrorOf(text), "t.toml:2: key '" + table + "." + rule) << text;
  }
}

TEST(TseOptions, ValidateWithoutAConfigNamesTheKey) {
  TseTrainOptions t;
  t.val_fraction = 0.0;
  try {
    t.Validate();
    FAIL();
  } catch (const KeyError& e) {
    EXPECT_EQ(e.key(), "tse.train.val_fraction");
    EXPECT_EQ(std::string(e.what()), "tse.train.val_fraction must lie in (0, 1)");
  }
}

}  // namespace
}  // namespace vsl::agents
