// The house (README "Layout"): every room includes only rooms on its own floor's list
// below it. Scans the sources so that an upward include fails the suite, not a review.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <string>

namespace vsl {
namespace {

namespace fs = std::filesystem;

// Room -> the rooms it may include (itself always). Mirrors the README's table.
const std::map<std::string, std::set<std::string>>& Allowed() {
  static const std::map<std::string, std::set<std::string>> kAllowed = {
      {"src/util", {}},
      {"src/model", {"src/util"}},
      {"src/io", {"src/model", "src/util"}},
      {"src/design", {"src/model", "src/util"}},
      {"src/control", {"src/design", "src/io", "src/model", "src/util"}},
      {"src/tse", {"src/design", "src/io", "src/model", "src/util"}},
      {"src/microsim", {"src/io", "src/model", "src/util"}},
      {"envs", {"src/control", "src/design", "src/io", "src/model", "src/tse", "src/util"}},
      {"src/closed_loop", {"src/control", "src/microsim", "src/io", "src/model", "src/util"}},
      {"src/planner", {"src/control", "src/design", "src/io", "src/model", "src/tse", "src/util"}},
      {"agents", {"envs", "src/io", "src/model", "src/tse", "src/util"}},
      // The Python module: every library room but agents (the trainer is not in it).
      {"python",
       {"envs", "src/closed_loop", "src/control", "src/design", "src/io", "src/microsim",
        "src/model", "src/planner", "src/tse", "src/util"}},
  };
  return kAllowed;
}

// The room an include path names: "src/x/..." -> "src/x", "envs/..." -> "envs".
std::string RoomOf(const std::string& include) {
  const size_t a = include.find('/');
  if (a == std::string::npos) return "";
  const std::string first = include.substr(0, a);
  if (first != "src") return first;
  const size_t b = include.find('/', a + 1);
  return b == std::string::npos ? "" : include.substr(0, b);
}

TEST(Layering, NoRoomIncludesAHigherOrASiblingRoom) {
  const fs::path root = VSL_SOURCE_DIR;
  const std::regex inc(R"(^\s*#\s*include\s+"([^"]+)\")");
  int files = 0;
  for (const auto& [room, allowed] : Allowed()) {
    ASSERT_TRUE(fs::is_directory(root / room)) << room;
    for (const auto& e : fs::recursive_directory_iterator(root / room)) {
      const std::string ext = e.path().extension().string();
      if (ext != ".h" && ext != ".cc" && ext != ".inc") continue;
      ++files;
      std::ifstream in(e.path());
      std::string line;
      int n = 0;
      while (std::getline(in, line)) {
        ++n;
        std::smatch m;
        if (!std::regex_search(line, m, inc)) continue;
        const std::string to = RoomOf(m[1].str());
        if (to.empty() || to == room) continue;
        if (!Allowed().count(to) && to != "tools") continue;  // not one of ours
        EXPECT_TRUE(allowed.count(to))
            << e.path().string() << ":" << n << ": " << room << " includes " << m[1].str()
            << " (room " << to << " is not below it)";
      }
    }
  }
  EXPECT_GT(files, 100);
}

TEST(Layering, RoomOfNamesTheRoom) {
  EXPECT_EQ(RoomOf("src/control/pipeline.h"), "src/control");
  EXPECT_EQ(RoomOf("envs/traffic_env.h"), "envs");
  EXPECT_EQ(RoomOf("src/util/input_error.h"), "src/util");
  EXPECT_EQ(RoomOf("gtest/gtest.h"), "gtest");
  EXPECT_EQ(RoomOf("vector"), "");
}

}  // namespace
}  // namespace vsl
