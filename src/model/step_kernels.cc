// One instance of step_kernels.inc per instruction-set path; see step_kernels.h and isa.h.
//
// Each path is a function attribute (target("...")), not a per-file -m flag: an inline
// function of a header or a template instantiated here keeps the default x86-64 target,
// so the linker can never pick an AVX copy of, say, std::vector::resize for the whole
// program. The ISA lists name features only, never arch=..., because GCC does not inline
// a default-target function (std::min, flux.h) into one with another arch.
#include "src/model/step_kernels.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "src/model/dynamic_zone.h"
#include "src/model/flux.h"
#include "src/model/moving_bottleneck.h"

namespace vsl::model {

#if defined(VSL_X86_ISA_PATHS)

namespace baseline {
#define VSL_KERNEL_FN
#include "src/model/step_kernels.inc"
#undef VSL_KERNEL_FN
}  // namespace baseline

namespace avx2 {
#define VSL_KERNEL_FN __attribute__((target("avx2,fma,bmi,bmi2")))
#include "src/model/step_kernels.inc"
#undef VSL_KERNEL_FN
}  // namespace avx2

namespace avx512 {
#define VSL_KERNEL_FN \
  __attribute__((target("avx512f,avx512cd,avx512bw,avx512dq,avx512vl,avx2,fma,bmi,bmi2")))
#include "src/model/step_kernels.inc"
#undef VSL_KERNEL_FN
}  // namespace avx512

#else

// A native build (-march=native for every file) or a non-x86-64 target: one path, the
// compiler's own flags.
namespace single {
#define VSL_KERNEL_FN
#include "src/model/step_kernels.inc"
#undef VSL_KERNEL_FN
}  // namespace single

#endif

namespace {

const SolverKernels& KernelsOf(Isa isa) {
#if defined(VSL_X86_ISA_PATHS)
  switch (isa) {
    case Isa::kAvx512:
      return avx512::kKernels;
    case Isa::kAvx2:
      return avx2::kKernels;
    default:
      return baseline::kKernels;
  }
#else
  (void)isa;
  return single::kKernels;
#endif
}

}  // namespace

const SolverKernels& KernelsFor(Isa isa) {
  if (!IsaAvailable(isa)) {
    throw std::invalid_argument(std::string("KernelsFor: instruction-set path '") + IsaName(isa) +
                                "' is not available (available: " + AvailableIsaList() + ")");
  }
  return KernelsOf(isa);
}

const SolverKernels& ActiveKernels() { return KernelsOf(ActiveIsa()); }

}  // namespace vsl::model
