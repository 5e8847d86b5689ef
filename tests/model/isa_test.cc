// Instruction-set paths: names, the choice, and refusing a path this CPU or binary lacks.
#include "src/model/isa.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>

#include "src/util/input_error.h"

namespace vsl::model {
namespace {

using ::testing::HasSubstr;

constexpr Isa kAll[] = {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative};

TEST(IsaTest, NamesRoundTrip) {
  for (Isa isa : kAll) EXPECT_EQ(ParseIsa(IsaName(isa), "x"), isa);
}

TEST(IsaTest, UnknownNameIsAnInputErrorNamingTheSource) {
  try {
    ParseIsa("sse9", "--isa");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("--isa"));
    EXPECT_THAT(e.what(), HasSubstr("sse9"));
    EXPECT_THAT(e.what(), HasSubstr("avx512"));
  }
}

TEST(IsaTest, AvailablePathsAreOrderedAndTheBestIsLast) {
  const std::vector<Isa> av = AvailableIsas();
  ASSERT_FALSE(av.empty());
  EXPECT_TRUE(std::is_sorted(av.begin(), av.end()));
  EXPECT_EQ(BestIsa(), av.back());
  for (Isa isa : kAll) {
    EXPECT_EQ(IsaAvailable(isa), std::find(av.begin(), av.end(), isa) != av.end());
  }
  // A portable build always has the baseline path; a native build only its own.
  EXPECT_NE(IsaAvailable(Isa::kBaseline), IsaAvailable(Isa::kNative));
#if defined(__x86_64__) && !defined(VSL_NATIVE_BUILD)
  // What this CPU reports decides the vector paths.
  __builtin_cpu_init();
  EXPECT_EQ(IsaAvailable(Isa::kAvx2), __builtin_cpu_supports("avx2") != 0);
  EXPECT_EQ(IsaAvailable(Isa::kAvx512),
            __builtin_cpu_supports("avx512f") != 0 && __builtin_cpu_supports("avx512bw") != 0 &&
                __builtin_cpu_supports("avx512dq") != 0 && __builtin_cpu_supports("avx512vl") != 0);
#endif
}

TEST(IsaTest, StartsOnTheForcedOrTheBestPath) {
  const char* forced = std::getenv(kIsaEnvVar);
  if (forced != nullptr && *forced != '\0') {
    EXPECT_STREQ(IsaName(ActiveIsa()), forced);
  } else {
    EXPECT_EQ(ActiveIsa(), BestIsa());
  }
}

TEST(IsaTest, SetActiveSwitchesAndRefusesAMissingPath) {
  const Isa saved = ActiveIsa();
  for (Isa isa : AvailableIsas()) {
    SetActiveIsa(isa, "test");
    EXPECT_EQ(ActiveIsa(), isa);
  }
  int refused = 0;
  for (Isa isa : kAll) {
    if (IsaAvailable(isa)) continue;
    ++refused;
    try {
      SetActiveIsa(isa, "--isa");
      FAIL() << IsaName(isa) << " accepted";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("--isa"));
      EXPECT_THAT(e.what(), HasSubstr(IsaName(isa)));
      EXPECT_THAT(e.what(), HasSubstr(AvailableIsaList()));
    }
  }
  EXPECT_GE(refused, 1);  // native in a portable build, the others in a native one
  SetActiveIsa(saved, "test");
}

}  // namespace
}  // namespace vsl::model
