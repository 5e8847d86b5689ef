// Replays every seed-corpus and regression input of the fuzz targets in the normal suite
// (tests/fuzz/corpus/<target>/, tests/fuzz/regressions/<target>/): an input that once
// crashed stays fixed. Inputs may only be rejected with vsl::InputError (fuzz_targets.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_targets.h"

namespace vsl::fuzz {
namespace {

namespace fs = std::filesystem;

struct Target {
  const char* name;
  int (*fn)(const uint8_t*, size_t);
};

int Replay(const Target& t) {
  int n = 0;
  for (const char* kind : {"corpus", "regressions"}) {
    const fs::path dir = fs::path(VSL_SOURCE_DIR) / "tests/fuzz" / kind / t.name;
    if (!fs::exists(dir)) continue;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& p : files) {
      std::ifstream in(p, std::ios::binary);
      const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      SCOPED_TRACE(p.string());
      EXPECT_NO_THROW(t.fn(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()));
      ++n;
    }
  }
  return n;
}

TEST(FuzzReplay, ConfigInputs) { EXPECT_GT(Replay({"config", FuzzConfig}), 0); }
TEST(FuzzReplay, TseCsvInputs) { EXPECT_GT(Replay({"tse", FuzzTseCsv}), 0); }
TEST(FuzzReplay, PingsCsvInputs) { EXPECT_GT(Replay({"pings", FuzzPingsCsv}), 0); }
TEST(FuzzReplay, PolicyInputs) { EXPECT_GT(Replay({"policy", FuzzPolicy}), 0); }

}  // namespace
}  // namespace vsl::fuzz
