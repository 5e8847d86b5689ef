// [tse.data] and [tse.fill] through their key lists (tse_config.cc, src/io/config_fields.h):
// a bad value is refused naming file, line and key in the wording of the hand-written parser
// they replaced, every key read is marked used, and the values land in their fields.
#include "src/tse/tse_config.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "src/io/config.h"
#include "tests/util/error_of.h"

namespace vsl::tse {
namespace {

using ::vsl::test::ErrorOf;

std::string ParseError(const std::string& text) {
  return ErrorOf([&] {
    const io::Config c = io::Config::FromString(text, "t.toml");
    ParseDatasetOptions(c.root().GetTable("tse"));
    ParseFillOptions(c.root().GetTable("tse"));
    c.CheckAllKeysUsed();
  });
}

TEST(TseConfig, ErrorMessagesNameFileLineAndKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[tse.data]\nhistory_steps = 0\n",
       "t.toml:2: key 'tse.data.history_steps': must be in [1, 120], got 0"},
      {"[tse.data]\nhistory_steps = 3000000000\n",
       "t.toml:2: key 'tse.data.history_steps': value 3000000000 out of range [-1e9, 1e9]"},
      {"[tse.data]\nhistory_steps = \"many\"\n",
       "t.toml:2: key 'tse.data.history_steps': expected an integer, got string"},
      {"[tse.data]\nhorizon_s = 70.0\nstep_s = 60.0\n",
       "t.toml:2: key 'tse.data.horizon_s': must be a multiple of step_s, got 70"},
      {"[tse.data]\nseverity_min = 0.5\nseverity_max = 0.1\n",
       "t.toml:3: key 'tse.data.severity_max': must be >= its _min, got 0.1"},
      {"[tse.data]\nenv_controller = 3\n",
       "t.toml:2: key 'tse.data.env_controller': expected a string, got integer"},
      {"[tse.data]\nnoise_std_mps = -1.0\n",
       "t.toml:2: key 'tse.data.noise_std_mps': must be >= 0, got -1"},
      {"[tse.fill]\nvanish = \"melt\"\n",
       "t.toml:2: key 'tse.fill.vanish': unknown value \"melt\" (expected \"hold\" or "
       "\"dissolve\")"},
      {"[tse.fill]\nmax_match_distance_m = -1.0\n",
       "t.toml:2: key 'tse.fill.max_match_distance_m': must be finite and > 0, got -1"},
      {"[tse.fill]\nnew_frontier_speed_mps = \"fast\"\n",
       "t.toml:2: key 'tse.fill.new_frontier_speed_mps': expected a number, got string"},
      {"[tse.data]\nbogus = 1\n", "t.toml:2: key 'tse.data.bogus': unknown key"},
      {"[tse.fill]\nvanish_s = 1\n", "t.toml:2: key 'tse.fill.vanish_s': unknown key"},
  };
  for (const auto& [text, want] : cases) EXPECT_EQ(ParseError(text), want) << text;
}

TEST(TseConfig, ReadsTheFieldsAndKeepsDefaults) {
  const io::Config c = io::Config::FromString(
      "[tse.data]\nhistory_steps = 12\nenv_days_fraction = 0.25\nenv_policy = \"p.pt\"\n"
      "[tse.fill]\nvanish = \"dissolve\"\nmax_match_distance_m = 300.0\n",
      "t.toml");
  const DatasetOptions d = ParseDatasetOptions(c.root().GetTable("tse"));
  const FillOptions f = ParseFillOptions(c.root().GetTable("tse"));
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
  const DatasetOptions dd;
  const FillOptions fd;
  EXPECT_EQ(d.history_steps, 12);
  EXPECT_EQ(d.env_days_fraction, 0.25);
  EXPECT_EQ(d.env_policy, "p.pt");
  EXPECT_EQ(d.step_s, dd.step_s);
  EXPECT_EQ(d.slowdown_alpha_max, dd.slowdown_alpha_max);
  EXPECT_EQ(f.vanish, VanishMode::kDissolve);
  EXPECT_EQ(f.max_match_distance_m, 300.0);
  EXPECT_EQ(f.new_frontier_speed_mps, fd.new_frontier_speed_mps);
  const io::Config none = io::Config::FromString("", "t.toml");
  EXPECT_EQ(ParseDatasetOptions(none.root().GetTable("tse")).history_steps, dd.history_steps);
  EXPECT_EQ(ParseFillOptions(none.root().GetTable("tse")).vanish, fd.vanish);
}

}  // namespace
}  // namespace vsl::tse
