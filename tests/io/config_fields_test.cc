// Keys bound to fields once (config_fields.h): reading keeps defaults for absent keys and
// names file, key and line for a wrong type; checking gives each bound's message, in list
// order, as KeyError "<prefix>.<key>"; the messages match the Validate() forms they replace.
#include "src/io/config_fields.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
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

enum class Color { kRed, kGreen, kBlue };
const char* ColorName(Color c) {
  static constexpr const char* kNames[] = {"red", "green", "blue"};
  return kNames[static_cast<int>(c)];
}
// Doubles a positive integer (a key with a rule of its own).
int Twice(const ConfigTable& t, const char* key, int def) {
  const int v = t.GetInt32(key, def);
  if (v < 1) t.Fail(key, "must be a positive integer");
  return 2 * v;
}

struct Inner {
  double gain = 1.0;
};
struct InnerKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("gain", o.gain);
  }
};
struct Outer {
  Color color = Color::kRed;
  std::array<double, 2> window = {0.0, 1.0};
  int lanes = 1;
  int doubled = 2;
  Inner inner;
};
struct OuterKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f.Choice("color", o.color, {Color::kRed, Color::kGreen, Color::kBlue}, ColorName);
    f.Array("window", o.window, "needs [start, end]", " values");
    f.IntInRange("lanes", o.lanes, 1, 8);
    f.Parsed("doubled", o.doubled, Twice);
    f.Table("inner", o.inner, InnerKeys{});
  }
};

TEST(ConfigFields, ChoiceArrayRangeParsedAndTable) {
  const Config c = Config::FromString(
      "[t]\ncolor = \"blue\"\nwindow = [2.0, 3.0]\nlanes = 4\ndoubled = 5\n[t.inner]\ngain = 0.5\n",
      "x.toml");
  Outer o;
  ReadTable(c.root(), "t", o, OuterKeys{});
  EXPECT_EQ(o.color, Color::kBlue);
  EXPECT_EQ(o.window, (std::array<double, 2>{2.0, 3.0}));
  EXPECT_EQ(o.lanes, 4);
  EXPECT_EQ(o.doubled, 10);
  EXPECT_EQ(o.inner.gain, 0.5);
  EXPECT_NO_THROW(c.CheckAllKeysUsed());
  Outer absent;
  ReadTable(c.root(), "none", absent, OuterKeys{});  // no table: the defaults
  EXPECT_EQ(absent.color, Color::kRed);
  EXPECT_EQ(absent.doubled, 2);
}

TEST(ConfigFields, ChoiceArrayRangeAndParsedMessages) {
  auto error = [](const std::string& text) {
    return ErrorOf([&] {
      const Config c = Config::FromString("[t]\n" + text, "x.toml");
      Outer o;
      ReadTable(c.root(), "t", o, OuterKeys{});
    });
  };
  EXPECT_EQ(error("color = \"mauve\"\n"),
            "x.toml:2: key 't.color': expected \"red\", \"green\" or \"blue\", got \"mauve\"");
  EXPECT_EQ(error("window = [1.0]\n"),
            "x.toml:2: key 't.window': needs [start, end], got 1 values");
  EXPECT_EQ(error("lanes = 9\n"), "x.toml:2: key 't.lanes': value 9 out of range [1, 8]");
  EXPECT_EQ(error("doubled = 0\n"), "x.toml:2: key 't.doubled': must be a positive integer");
  EXPECT_EQ(error("[t.inner]\ngain = \"x\"\n"),
            "x.toml:3: key 't.inner.gain': expected a number, got string");
  EXPECT_EQ(internal::NameList({"a"}), "\"a\"");
  EXPECT_EQ(internal::NameList({"a", "b"}), "\"a\" or \"b\"");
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
