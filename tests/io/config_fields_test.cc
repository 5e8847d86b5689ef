// Keys bound to fields once (config_fields.h): reading keeps defaults for absent keys and
// names file, key and line for a wrong type; checking gives each bound's message, in list
// order, as KeyError "<prefix>.<key>"; the messages match the Validate() forms they replace.
#include "src/io/config_fields.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "tests/util/error_of.h"

namespace vsl::io {
namespace {

using ::testing::HasSubstr;

struct Opts {
  int count = 3;
  double rate = 0.5;
  double share = 0.25;
  std::string mode = "a";
  uint64_t seed = 1;
  bool flag = false;
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("count", o.count, InRange(1, 10));
    f("rate", o.rate, FiniteAbove(0));
    f("share", o.share, LiesIn('[', 0, 1, ')'));
    f("mode", o.mode);
    f.Check("mode", o.mode == "a" || o.mode == "b",
            "must be \"a\" or \"b\", got \"" + o.mode + "\"");
    f("seed", o.seed);
    f("flag", o.flag);
  }
};

using ::vsl::test::ErrorOf;

TEST(ConfigFields, ReadsPresentKeysAndKeepsDefaults) {
  const Config c =
      Config::FromString("[t]\ncount = 7\nmode = \"b\"\nseed = 9\nflag = true\n", "x.toml");
  Opts o;
  ReadFields(*c.root().GetTable("t"), o);
  EXPECT_EQ(o.count, 7);
  EXPECT_EQ(o.rate, 0.5);
  EXPECT_EQ(o.share, 0.25);
  EXPECT_EQ(o.mode, "b");
  EXPECT_EQ(o.seed, 9u);
  EXPECT_TRUE(o.flag);
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
  EXPECT_NO_THROW(CheckFields("t", o));
}

TEST(ConfigFields, ReadErrorsNameFileKeyAndLine) {
  const Config c = Config::FromString("[t]\nrate = 1.0\ncount = \"many\"\n", "x.toml");
  Opts o;
  EXPECT_THAT(ErrorOf([&] { ReadFields(*c.root().GetTable("t"), o); }), HasSubstr("x.toml:3"));
  const Config s = Config::FromString("[t]\nseed = -2\n", "y.toml");
  const std::string e = ErrorOf([&] { ReadFields(*s.root().GetTable("t"), o); });
  EXPECT_THAT(e, HasSubstr("y.toml:2"));
  EXPECT_THAT(e, HasSubstr("t.seed': must be >= 0"));
}

TEST(ConfigFields, CheckMessagesInListOrder) {
  Opts o;
  o.count = 11;
  o.rate = std::numeric_limits<double>::infinity();
  EXPECT_EQ(ErrorOf([&] { CheckFields("p", o); }), "p.count must be in [1, 10]");
  o.count = 1;
  EXPECT_EQ(ErrorOf([&] { CheckFields("p", o); }), "p.rate must be finite and > 0");
  o.rate = 2;
  o.share = 1;
  EXPECT_EQ(ErrorOf([&] { CheckFields("p", o); }), "p.share must lie in [0, 1)");
  o.share = NAN;
  EXPECT_EQ(ErrorOf([&] { CheckFields("p", o); }), "p.share must lie in [0, 1)");
  o.share = 0;
  o.mode = "c";
  EXPECT_EQ(ErrorOf([&] { CheckFields("", o); }), "mode must be \"a\" or \"b\", got \"c\"");
}

TEST(ConfigFields, Bounds) {
  EXPECT_EQ(Above(0).message, "must be > 0");
  EXPECT_FALSE(Above(0).Holds(0));
  EXPECT_FALSE(Above(0).Holds(std::numeric_limits<double>::infinity()));
  EXPECT_EQ(AtLeast(1).message, "must be >= 1");
  EXPECT_TRUE(AtLeast(1).Holds(1));
  EXPECT_FALSE(AtLeast(0).Holds(NAN));
  EXPECT_EQ(LiesIn('(', 0, 0.5, ']').message, "must lie in (0, 0.5]");
  EXPECT_TRUE(LiesIn('(', 0, 0.5, ']').Holds(0.5));
  EXPECT_FALSE(LiesIn('(', 0, 0.5, ']').Holds(0));
  EXPECT_TRUE(Unbounded().Holds(NAN));
}

}  // namespace
}  // namespace vsl::io
