#include "src/util/blas.h"

#include <dlfcn.h>
#include <strings.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace vsl {
namespace {

std::string RealPath(const char* path) {
  if (path == nullptr || *path == '\0') return "";
  char buf[PATH_MAX];
  return realpath(path, buf) != nullptr ? std::string(buf) : std::string(path);
}

}  // namespace

const char* PinnedBlasCoretype() { return VSL_OPENBLAS_CORETYPE; }

std::string ExpectedBlasLibrary() { return RealPath(VSL_OPENBLAS_LIBRARY); }

BlasInfo QueryBlas() {
  BlasInfo info;
  // RTLD_DEFAULT searches the global scope in the order the dynamic linker bound LibTorch's
  // and Ipopt's undefined sgemm_ to, so this is the library their calls land in.
  void* sym = dlsym(RTLD_DEFAULT, "sgemm_");
  Dl_info where{};
  if (sym == nullptr || dladdr(sym, &where) == 0 || where.dli_fname == nullptr) return info;
  info.sgemm_library = RealPath(where.dli_fname);
  // The kernel of that same object (another OpenBLAS could be loaded beside it).
  void* handle = dlopen(where.dli_fname, RTLD_LAZY | RTLD_NOLOAD);
  if (handle == nullptr) return info;
  using NameFn = char* (*)();
  if (auto* core = reinterpret_cast<NameFn>(dlsym(handle, "openblas_get_corename"))) {
    if (const char* name = core()) info.coretype = name;
  }
  if (auto* config = reinterpret_cast<NameFn>(dlsym(handle, "openblas_get_config"))) {
    if (const char* text = config()) info.config = text;
  }
  dlclose(handle);
  return info;
}

std::string BlasMismatch(const BlasInfo& info) {
  const std::string expected = ExpectedBlasLibrary();
  if (expected.empty()) return "";  // built with -DVSL_OWN_BLAS=OFF: nothing is promised
  if (info.sgemm_library != expected) {
    return "sgemm_ is served by '" + info.sgemm_library + "', expected '" + expected + "'";
  }
  const std::string pinned = PinnedBlasCoretype();
  if (!pinned.empty() && strcasecmp(info.coretype.c_str(), pinned.c_str()) != 0) {
    return "OpenBLAS runs the '" + info.coretype + "' kernel, expected '" + pinned +
           "' (OPENBLAS_CORETYPE must be set before the process starts)";
  }
  return "";
}

std::string RequestedBlasCoretypeError(const BlasInfo& info) {
  const char* requested = std::getenv("VSL_BLAS_CORETYPE");
  if (requested == nullptr || *requested == '\0' || ExpectedBlasLibrary().empty()) return "";
  if (strcasecmp(info.coretype.c_str(), requested) == 0) return "";
  return std::string("VSL_BLAS_CORETYPE='") + requested + "': OpenBLAS runs the '" + info.coretype +
         "' kernel instead (an unknown kernel name, or one this OpenBLAS build lacks; "
         "names as in openblas_get_corename(), e.g. Prescott, Core2, Haswell, Zen)";
}

void PinBlasCoretype(char** argv) {
  // The pinned kernel, or the one VSL_BLAS_CORETYPE names (for measuring kernels). An
  // OPENBLAS_CORETYPE inherited from the environment is overridden: a shell or a CI image
  // that exports another kernel (this project's sandbox exports Haswell) would otherwise
  // train other bits than the shipped checkpoints.
  const char* requested = std::getenv("VSL_BLAS_CORETYPE");
  const std::string want =
      requested != nullptr && *requested != '\0' ? std::string(requested) : PinnedBlasCoretype();
  if (want.empty()) return;
  const char* have = std::getenv("OPENBLAS_CORETYPE");
  if (have != nullptr && want == have) return;  // pinned already (our re-exec, ctest, a caller)
  if (std::getenv("VSL_BLAS_PINNED") != nullptr) return;  // a re-exec that lost the value
  setenv("OPENBLAS_CORETYPE", want.c_str(), 1);
  setenv("OPENBLAS_NUM_THREADS", "1", 0);
  setenv("VSL_BLAS_PINNED", "1", 1);
  execv("/proc/self/exe", argv);
  // Still here: the kernel stays the one OpenBLAS picked for this CPU (other bits).
  std::fprintf(stderr, "vsl: warning: could not re-execute with OPENBLAS_CORETYPE=%s (%s)\n",
               want.c_str(), std::strerror(errno));
}

}  // namespace vsl
