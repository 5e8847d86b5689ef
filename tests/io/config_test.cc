#include "src/io/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <string>

#include "src/util/input_error.h"
#include "tests/util/error_of.h"

namespace vsl::io {
namespace {

using ::testing::HasSubstr;

// Runs f and returns the InputError message ("" if nothing was thrown).
using ::vsl::test::ErrorOf;

const char kText[] = R"(# line 1
[road]
length_m = 3000.0
cells = 400
name = "A"
fast = true
probes_m = [100.0, 2000]

[[road.zone]]
start_m = 1.0
end_m = 2.0

[[road.zone]]
start_m = 3.0
end_m = 4.0
)";

TEST(ConfigTest, TypedGettersAndDefaults) {
  Config c = Config::FromString(kText, "t.toml");
  ConfigTable road = *c.root().GetTable("road");
  EXPECT_DOUBLE_EQ(road.GetDouble("length_m"), 3000.0);
  EXPECT_DOUBLE_EQ(road.GetDouble("cells"), 400.0);  // integer accepted as double
  EXPECT_EQ(road.GetInt("cells"), 400);
  EXPECT_EQ(road.GetString("name"), "A");
  EXPECT_TRUE(road.GetBool("fast"));
  EXPECT_EQ(road.GetDoubleArray("probes_m"), (std::vector<double>{100.0, 2000.0}));
  EXPECT_DOUBLE_EQ(road.GetDouble("absent", 7.5), 7.5);
  EXPECT_EQ(road.GetInt("absent", 3), 3);
  EXPECT_EQ(road.GetString("absent", "x"), "x");
  EXPECT_FALSE(road.GetBool("absent", false));
  EXPECT_FALSE(c.root().GetTable("nothing").has_value());
  const auto zones = road.GetTableArray("zone");
  ASSERT_EQ(zones.size(), 2u);
  EXPECT_DOUBLE_EQ(zones[1].GetDouble("start_m"), 3.0);
  EXPECT_EQ(zones[1].Path("start_m"), "road.zone[1].start_m");
  EXPECT_TRUE(c.root().GetTableArray("none").empty());
}

TEST(ConfigTest, UnknownKeyNamesFileAndLine) {
  Config c = Config::FromString(kText, "t.toml");
  ConfigTable road = *c.root().GetTable("road");
  road.GetDouble("length_m");
  road.GetInt("cells");
  road.GetString("name");
  road.GetBool("fast");
  road.GetDoubleArray("probes_m");
  auto zones = road.GetTableArray("zone");
  zones[0].GetDouble("start_m");
  zones[0].GetDouble("end_m");
  zones[1].GetDouble("start_m");
  // zones[1].end_m (line 15) is never read.
  const std::string msg = ErrorOf([&] { c.CheckAllKeysUsed(); });
  EXPECT_THAT(msg, HasSubstr("t.toml:15"));
  EXPECT_THAT(msg, HasSubstr("road.zone[1].end_m"));
  EXPECT_THAT(msg, HasSubstr("unknown key"));
  zones[1].GetDouble("end_m");
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
}

TEST(ConfigTest, UnknownTopLevelTable) {
  Config c = Config::FromString("[road]\nx = 1\n[extra]\ny = 2\n", "t.toml");
  c.root().GetTable("road")->GetInt("x");
  const std::string msg = ErrorOf([&] { c.CheckAllKeysUsed(); });
  EXPECT_THAT(msg, HasSubstr("key 'extra'"));
  EXPECT_THAT(msg, HasSubstr("t.toml:3"));
}

TEST(ConfigTest, WrongTypeNamesKeyAndLine) {
  Config c = Config::FromString(kText, "t.toml");
  ConfigTable road = *c.root().GetTable("road");
  std::string msg = ErrorOf([&] { road.GetDouble("name"); });
  EXPECT_THAT(msg, HasSubstr("t.toml:5: key 'road.name': expected a number, got string"));
  msg = ErrorOf([&] { road.GetInt("length_m"); });
  EXPECT_THAT(msg, HasSubstr("t.toml:3: key 'road.length_m': expected an integer, got float"));
  msg = ErrorOf([&] { road.GetBool("cells"); });
  EXPECT_THAT(msg, HasSubstr("key 'road.cells': expected true or false"));
  msg = ErrorOf([&] { road.GetString("cells"); });
  EXPECT_THAT(msg, HasSubstr("key 'road.cells': expected a string"));
  msg = ErrorOf([&] { road.GetDoubleArray("name"); });
  EXPECT_THAT(msg, HasSubstr("expected an array of numbers"));
  msg = ErrorOf([&] { road.GetTable("length_m"); });
  EXPECT_THAT(msg, HasSubstr("expected a table"));
  msg = ErrorOf([&] { c.root().GetTableArray("road"); });
  EXPECT_THAT(msg, HasSubstr("expected an array of tables"));
}

TEST(ConfigTest, WrongArrayElementType) {
  Config c = Config::FromString("a = [1.0, \"x\"]\n", "t.toml");
  EXPECT_THAT(ErrorOf([&] { c.root().GetDoubleArray("a"); }),
              HasSubstr("t.toml:1: key 'a': expected an array of numbers, found a string"));
}

TEST(ConfigTest, MissingKeyNamesKey) {
  Config c = Config::FromString(kText, "t.toml");
  ConfigTable road = *c.root().GetTable("road");
  const std::string msg = ErrorOf([&] { road.GetDouble("speed_limit_mps"); });
  EXPECT_THAT(msg, HasSubstr("key 'road.speed_limit_mps': missing required key"));
  EXPECT_THAT(msg, HasSubstr("t.toml"));
}

TEST(ConfigTest, NonFiniteRejected) {
  Config c = Config::FromString("a = nan\nb = inf\n", "t.toml");
  EXPECT_THAT(ErrorOf([&] { c.root().GetDouble("a"); }), HasSubstr("finite"));
  EXPECT_THAT(ErrorOf([&] { c.root().GetDouble("b"); }), HasSubstr("finite"));
}

TEST(ConfigTest, RangeChecks) {
  Config c = Config::FromString("a = 2.0\n", "t.toml");
  ConfigTable r = c.root();
  EXPECT_DOUBLE_EQ(r.CheckRange("a", 2.0, 0.0, 2.0), 2.0);
  EXPECT_THAT(ErrorOf([&] { r.CheckRangeOpen("a", 2.0, 0.0, 2.0); }),
              HasSubstr("t.toml:1: key 'a': value 2 out of range (0, 2)"));
  EXPECT_THAT(ErrorOf([&] { r.CheckRange("a", 2.0, 0.0, 1.0); }),
              HasSubstr("value 2 out of range [0, 1]"));
}

TEST(ConfigTest, NotToml) {
  const std::string msg = ErrorOf([] { Config::FromString("[road\nlength_m = 1\n", "bad.toml"); });
  EXPECT_THAT(msg, HasSubstr("bad.toml:1: not valid TOML"));
}

TEST(ConfigTest, UnreadableFile) {
  EXPECT_THAT(ErrorOf([] { Config::LoadFile("/nonexistent/dir/x.toml"); }),
              HasSubstr("/nonexistent/dir/x.toml: cannot read config file"));
  // A directory would otherwise read as an empty (valid) document.
  const std::string dir = ::testing::TempDir();
  EXPECT_THAT(ErrorOf([&] { Config::LoadFile(dir); }), HasSubstr("cannot read config file"));
}

TEST(ConfigTest, LoadFileReportsPath) {
  const std::string path =
      ::testing::TempDir() + "/config_test_" + std::to_string(::getpid()) + ".toml";
  {
    std::ofstream f(path);
    f << "[sim]\nt_final_s = 5\nbogus = 1\n";
  }
  Config c = Config::LoadFile(path);
  EXPECT_EQ(c.source_name(), path);
  c.root().GetTable("sim")->GetDouble("t_final_s");
  EXPECT_THAT(ErrorOf([&] { c.CheckAllKeysUsed(); }), HasSubstr(path + ":3: key 'sim.bogus'"));
  std::remove(path.c_str());
}

TEST(ConfigTest, OverridesApplyWithTypes) {
  Config c = Config::FromString(
      kText, "t.toml",
      {"road.length_m=5000", "road.name=B", "road.fast=false", "road.probes_m=[1, 2, 3]",
       "sim.t_final_s=60.0", "boundary.upstream=\"inflow\""});
  ConfigTable road = *c.root().GetTable("road");
  EXPECT_DOUBLE_EQ(road.GetDouble("length_m"), 5000.0);
  EXPECT_EQ(road.GetString("name"), "B");  // bare word taken as a string
  EXPECT_FALSE(road.GetBool("fast"));
  EXPECT_EQ(road.GetDoubleArray("probes_m").size(), 3u);
  EXPECT_DOUBLE_EQ(c.root().GetTable("sim")->GetDouble("t_final_s"), 60.0);
  EXPECT_EQ(c.root().GetTable("boundary")->GetString("upstream"), "inflow");
  EXPECT_TRUE(c.IsOverride("road.length_m"));
  EXPECT_FALSE(c.IsOverride("road.cells"));
  // Errors on an overridden key say "--set".
  EXPECT_THAT(ErrorOf([&] { road.GetString("length_m"); }),
              HasSubstr("--set: key 'road.length_m': expected a string, got integer"));
  // The effective config carries the override.
  EXPECT_THAT(c.ToToml(), HasSubstr("5000"));
}

TEST(ConfigTest, UnknownOverrideKeySaysSet) {
  Config c =
      Config::FromString("[sim]\nt_final_s = 1\n", "t.toml", {"sim.t_finl_s=2", "newtable.k=1"});
  c.root().GetTable("sim")->GetDouble("t_final_s");
  std::string msg = ErrorOf([&] { c.CheckAllKeysUsed(); });
  EXPECT_THAT(msg, HasSubstr("--set: key 'newtable'"));
  c.root().GetTable("newtable")->GetInt("k");
  msg = ErrorOf([&] { c.CheckAllKeysUsed(); });
  EXPECT_THAT(msg, HasSubstr("--set: key 'sim.t_finl_s': unknown key"));
}

TEST(ConfigTest, BadOverridesAreNamed) {
  EXPECT_THAT(ErrorOf([] { Config::FromString("", "t", {"noequals"}); }),
              HasSubstr("--set 'noequals': expected dotted.key=value"));
  EXPECT_THAT(ErrorOf([] { Config::FromString("", "t", {"=3"}); }), HasSubstr("--set '=3'"));
  EXPECT_THAT(ErrorOf([] { Config::FromString("", "t", {"a..b=3"}); }),
              HasSubstr("--set 'a..b': empty key component"));
  EXPECT_THAT(ErrorOf([] { Config::FromString("a = 1\n", "t", {"a.b=3"}); }),
              HasSubstr("--set 'a.b=3': 'a' is not a table"));
  EXPECT_THAT(ErrorOf([] { Config::FromString("", "t", {"a=1\nb=2"}); }),
              HasSubstr("not a single TOML value"));
}

TEST(ConfigTest, OverrideIntoArrayOfTables) {
  Config c = Config::FromString(kText, "t.toml", {"road.zone[1].end_m=9.5"});
  const auto zones = c.root().GetTable("road")->GetTableArray("zone");
  EXPECT_EQ(zones[1].GetDouble("end_m"), 9.5);
  EXPECT_EQ(zones[0].GetDouble("end_m"), 2.0);
  EXPECT_TRUE(c.IsOverride("road.zone[1].end_m"));
  EXPECT_THAT(ErrorOf([&] { zones[1].GetInt("end_m"); }),
              HasSubstr("--set: key 'road.zone[1].end_m'"));
  EXPECT_THAT(ErrorOf([] { Config::FromString(kText, "t", {"road.zone[2].end_m=1"}); }),
              HasSubstr("'zone' has 2 entries"));
  EXPECT_THAT(ErrorOf([] { Config::FromString(kText, "t", {"road.zone[x].end_m=1"}); }),
              HasSubstr("bad index in 'zone[x]'"));
  EXPECT_THAT(ErrorOf([] { Config::FromString(kText, "t", {"road.zone[-1].end_m=1"}); }),
              HasSubstr("bad index"));
  EXPECT_THAT(ErrorOf([] { Config::FromString(kText, "t", {"road.cells[0].x=1"}); }),
              HasSubstr("'cells' is not an array of tables"));
  EXPECT_THAT(ErrorOf([] { Config::FromString(kText, "t", {"road.probes_m[0]=1"}); }),
              HasSubstr("not one element"));
}

TEST(ConfigTest, EmptyArrayOfTablesIsNone) {
  Config c = Config::FromString("av = []\n", "t.toml");
  EXPECT_TRUE(c.root().GetTableArray("av").empty());
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
}

TEST(ConfigTest, ToTomlRoundTrips) {
  Config a = Config::FromString(kText, "t.toml", {"road.cells=10"});
  Config b = Config::FromString(a.ToToml(), "round.toml");
  ConfigTable ra = *a.root().GetTable("road"), rb = *b.root().GetTable("road");
  EXPECT_EQ(rb.GetInt("cells"), 10);
  EXPECT_EQ(ra.GetDouble("length_m"), rb.GetDouble("length_m"));
  EXPECT_EQ(ra.GetDoubleArray("probes_m"), rb.GetDoubleArray("probes_m"));
  EXPECT_EQ(rb.GetTableArray("zone").size(), 2u);
  EXPECT_EQ(rb.GetTableArray("zone")[1].GetDouble("end_m"), 4.0);
  EXPECT_EQ(b.ToToml(), a.ToToml());
}

}  // namespace
}  // namespace vsl::io
