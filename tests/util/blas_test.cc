// The owned BLAS (src/util/blas.h): the process's sgemm_ is the serial OpenBLAS CMake linked,
// running the pinned kernel (ctest sets OPENBLAS_CORETYPE for every test process).
#include "src/util/blas.h"

#include <gtest/gtest.h>

#include <cstdlib>

namespace vsl {
namespace {

TEST(BlasTest, SgemmIsTheOwnedOpenBlasWithThePinnedKernel) {
  if (ExpectedBlasLibrary().empty()) GTEST_SKIP() << "built with -DVSL_OWN_BLAS=OFF";
  const BlasInfo info = QueryBlas();
  EXPECT_EQ(BlasMismatch(info), "") << "sgemm_ from '" << info.sgemm_library << "', kernel '"
                                    << info.coretype << "', " << info.config;
  EXPECT_EQ(info.sgemm_library, ExpectedBlasLibrary());
  EXPECT_FALSE(info.config.empty());  // OpenBLAS answers openblas_get_config
}

TEST(BlasTest, MismatchNamesTheLibraryAndTheKernel) {
  if (ExpectedBlasLibrary().empty()) GTEST_SKIP() << "built with -DVSL_OWN_BLAS=OFF";
  BlasInfo reference{"/usr/lib/x86_64-linux-gnu/blas/libblas.so.3.11.0", "", ""};
  EXPECT_NE(BlasMismatch(reference).find("libblas.so.3.11.0"), std::string::npos);
  if (std::string(PinnedBlasCoretype()).empty()) return;  // non-x86: no kernel pinned
  BlasInfo other{ExpectedBlasLibrary(), "Cooperlake", ""};
  const std::string why = BlasMismatch(other);
  EXPECT_NE(why.find("Cooperlake"), std::string::npos) << why;
  EXPECT_NE(why.find(PinnedBlasCoretype()), std::string::npos) << why;
  other.coretype = PinnedBlasCoretype();
  EXPECT_EQ(BlasMismatch(other), "");
}

}  // namespace
}  // namespace vsl
