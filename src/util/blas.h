// The BLAS vsl owns (issue 29; docs/performance.md "Which BLAS"). Every vsl binary links
// Debian's serial OpenBLAS explicitly (CMake: VSL_OPENBLAS_LIBRARY), so its sgemm_ serves
// LibTorch, Ipopt and MUMPS whatever the machine's libblas.so.3 alternative points to: the
// library is a direct dependency of the executable, and the dynamic linker searches the
// executable's direct dependencies before LibTorch's own libblas.so.3 (ELF breadth-first
// lookup order). OpenBLAS is built with DYNAMIC_ARCH and each kernel rounds differently, so
// the kernel is pinned: OPENBLAS_CORETYPE is read by the library's constructor, before
// main, and `vsl` therefore re-executes itself once with it set (PinBlasCoretype).
#ifndef VSL_SRC_UTIL_BLAS_H_
#define VSL_SRC_UTIL_BLAS_H_

#include <string>

namespace vsl {

// The kernel every x86-64 CPU runs (SSE3); empty where no kernel is pinned (non-x86).
const char* PinnedBlasCoretype();

// Which library serves sgemm_ in this process, and which OpenBLAS kernel it runs.
struct BlasInfo {
  std::string sgemm_library;  // resolved path of the object that defines sgemm_ ("" none)
  std::string coretype;       // openblas_get_corename(), "" when not OpenBLAS
  std::string config;         // openblas_get_config(), "" when not OpenBLAS
};
BlasInfo QueryBlas();

// The expected library's resolved path (VSL_OPENBLAS_LIBRARY at configure time).
std::string ExpectedBlasLibrary();

// "" when this process runs the owned BLAS with the pinned kernel, else what differs
// ("sgemm_ is served by /usr/lib/.../libblas.so.3.11.0, expected ...").
std::string BlasMismatch(const BlasInfo& info);

// Called first in main: unless OPENBLAS_CORETYPE already names the pinned kernel (or the one
// VSL_BLAS_CORETYPE asks for, to measure another kernel), sets it (and OPENBLAS_NUM_THREADS=1)
// and re-executes /proc/self/exe with the same arguments, once (VSL_BLAS_PINNED guards
// against a loop). An OPENBLAS_CORETYPE inherited from the environment is overridden, so the
// bits do not depend on the caller's shell. Returns only when no re-exec happened (or it
// failed, with a warning on stderr).
void PinBlasCoretype(char** argv);

// "" unless VSL_BLAS_CORETYPE asks for a kernel that this process does not run (OpenBLAS
// falls back to the CPU's own kernel for a name it does not know, and would then train other
// bits silently): then the message names the variable, the value and the kernel that runs.
// Always "" in a build that owns no BLAS (-DVSL_OWN_BLAS=OFF).
std::string RequestedBlasCoretypeError(const BlasInfo& info);

}  // namespace vsl

#endif  // VSL_SRC_UTIL_BLAS_H_
