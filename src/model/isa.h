// Instruction-set paths of the solver's hot loops (runtime dispatch).
//
// One portable binary holds the same kernels (step_kernels.inc) compiled for several
// instruction sets and runs the best one this CPU supports:
//   baseline  x86-64 (SSE2), runs on every x86-64 CPU
//   avx2      AVX2 + FMA + BMI1/2 (the x86-64-v3 vector set)
//   avx512    AVX-512 F/CD/BW/DQ/VL (the x86-64-v4 vector set), 512-bit vectors
// The path is chosen once at start-up; the environment variable VSL_ISA=<name> forces one
// (for tests and comparisons), and a forced path this CPU or binary lacks stops the program
// at start-up with exit code 2 and a message naming the variable and the paths it has.
// A -DVSL_NATIVE=ON build has a single path, "native" (-march=native).
//
// Every path gives bit-identical results: floating-point contraction is off project-wide
// (-ffp-contract=off, CMakeLists.txt), so no path fuses a multiply and an add, and the
// vectorized loops do the same IEEE operations per cell in the same order as scalar code
// (reductions use fixed partial sums, time_stepper.h). tests/model/isa_test.cc checks it.
#ifndef VSL_SRC_MODEL_ISA_H_
#define VSL_SRC_MODEL_ISA_H_

#include <string>
#include <vector>

namespace vsl::model {

enum class Isa { kBaseline, kAvx2, kAvx512, kNative };

// The environment variable that forces a path.
inline constexpr const char* kIsaEnvVar = "VSL_ISA";

const char* IsaName(Isa isa);
// Parses a path name; throws vsl::InputError naming `what` (e.g. "--isa") and the known names.
Isa ParseIsa(const std::string& name, const std::string& what);
// The paths compiled into this binary that this CPU can run, slowest first.
std::vector<Isa> AvailableIsas();
bool IsaAvailable(Isa isa);
// The fastest available path (what runs unless forced).
Isa BestIsa();
// The path the solver runs now.
Isa ActiveIsa();
// Forces the path the solver runs from now on (all threads). Throws vsl::InputError naming
// `what` when this CPU or binary lacks it. Not meant to be called while roads are stepping.
void SetActiveIsa(Isa isa, const std::string& what);
// "baseline, avx2, avx512": the available paths, for messages.
std::string AvailableIsaList();

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_ISA_H_
