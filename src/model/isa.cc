// Instruction-set paths and the start-up choice; see isa.h.
#include "src/model/isa.h"

#include <atomic>
#include <cstdio>
#include <cstdlib>

#include "src/model/step_kernels.h"
#include "src/util/input_error.h"

namespace vsl::model {
namespace {

bool CpuRuns(Isa isa) {
#if defined(VSL_NATIVE_BUILD)
  return isa == Isa::kNative;  // the build machine's own instruction set, nothing else
#elif defined(VSL_X86_ISA_PATHS)
  // __builtin_cpu_supports also checks that the OS saves the vector registers (XGETBV).
  // It may run from a static initializer, before libgcc's own constructor.
  __builtin_cpu_init();
  switch (isa) {
    case Isa::kBaseline:
      return true;
    case Isa::kAvx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
             __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2");
    case Isa::kAvx512:
      return CpuRuns(Isa::kAvx2) && __builtin_cpu_supports("avx512f") &&
             __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512bw") &&
             __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
    case Isa::kNative:
      return false;
  }
  return false;
#else
  return isa == Isa::kBaseline;  // not x86-64 (or another compiler): the portable path only
#endif
}

constexpr Isa kAllIsas[] = {Isa::kBaseline, Isa::kAvx2, Isa::kAvx512, Isa::kNative};

// The path at start-up: VSL_ISA if set (a path this CPU lacks ends the program: a forced
// comparison must never silently run another path), else the best one.
Isa StartupIsa() {
  const char* forced = std::getenv(kIsaEnvVar);
  if (forced == nullptr || *forced == '\0') return BestIsa();
  try {
    const Isa isa = ParseIsa(forced, kIsaEnvVar);
    if (!IsaAvailable(isa)) {
      throw InputError(std::string(kIsaEnvVar) + "=" + forced +
                       ": this CPU or binary has no such path (available: " + AvailableIsaList() +
                       ")");
    }
    return isa;
  } catch (const InputError& e) {
    std::fprintf(stderr, "vsl: %s\n", e.what());
    std::exit(2);
  }
}

std::atomic<Isa>& ActiveSlot() {
  static std::atomic<Isa> slot{StartupIsa()};
  return slot;
}

// Resolve (and check VSL_ISA) before main, so a bad value stops the program before it
// writes anything.
[[maybe_unused]] const bool kResolvedAtStartup = (ActiveSlot(), true);

}  // namespace

const char* IsaName(Isa isa) {
  switch (isa) {
    case Isa::kBaseline:
      return "baseline";
    case Isa::kAvx2:
      return "avx2";
    case Isa::kAvx512:
      return "avx512";
    case Isa::kNative:
      return "native";
  }
  return "?";
}

Isa ParseIsa(const std::string& name, const std::string& what) {
  for (Isa isa : kAllIsas) {
    if (name == IsaName(isa)) return isa;
  }
  throw InputError(what + ": unknown instruction-set path '" + name +
                   "' (known: baseline, avx2, avx512, native)");
}

bool IsaAvailable(Isa isa) { return CpuRuns(isa); }

std::vector<Isa> AvailableIsas() {
  std::vector<Isa> out;
  for (Isa isa : kAllIsas) {
    if (IsaAvailable(isa)) out.push_back(isa);
  }
  return out;
}

std::string AvailableIsaList() {
  std::string s;
  for (Isa isa : AvailableIsas()) s += (s.empty() ? "" : ", ") + std::string(IsaName(isa));
  return s;
}

Isa BestIsa() { return AvailableIsas().back(); }

Isa ActiveIsa() { return ActiveSlot().load(std::memory_order_relaxed); }

void SetActiveIsa(Isa isa, const std::string& what) {
  if (!IsaAvailable(isa)) {
    throw InputError(what + ": this CPU or binary has no instruction-set path '" + IsaName(isa) +
                     "' (available: " + AvailableIsaList() + ")");
  }
  ActiveSlot().store(isa, std::memory_order_relaxed);
}

}  // namespace vsl::model
