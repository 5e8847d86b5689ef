// The controller registry: the one spelling of "what sets the AVs' targets", shared by
// `vsl evaluate` (the RL env), `vsl plan` and `vsl microsim`:
//   none          no control: the AVs drive as the traffic (humans) do; nothing is planned
//   constant:<r>  the pipeline with a constant rho_b = r veh/m (in the policy's units)
//   sweep         constants on an even grid over the action bounds (expands to constant:*)
//   policy        the pipeline with the learned policy's rho_b (a TorchScript file)
//   mpc           the pipeline with the optimal planner in place of the buffer design
#ifndef VSL_SRC_CONTROL_CONTROLLER_H_
#define VSL_SRC_CONTROL_CONTROLLER_H_

#include <string>
#include <vector>

#include "src/control/pipeline.h"

namespace vsl::control {

enum class ControllerKind { kNone, kConstant, kSweep, kPolicy, kMpc };

struct ControllerSpec {
  ControllerKind kind = ControllerKind::kNone;
  double rho_b = 0.0;  // kConstant, veh/m
  std::string name;    // as printed: "none", "constant:0.26", "sweep", "policy", "mpc"
  // The name in file and HDF5 group names ("constant_0.26").
  std::string tag() const;
  bool plans() const { return kind != ControllerKind::kNone; }
  bool needs_policy() const { return kind == ControllerKind::kPolicy; }
  TargetMode target_mode() const {
    return kind == ControllerKind::kMpc ? TargetMode::kMpc : TargetMode::kDesign;
  }
};

// Parses one token; vsl::InputError "<what>: unknown controller '<text>' (expected ...)"
// naming the token (exit 2) otherwise. constant:<r> needs a finite r > 0.
ControllerSpec ParseController(const std::string& text, const std::string& what);
// Several tokens; a name given twice is an error naming it.
std::vector<ControllerSpec> ParseControllers(const std::vector<std::string>& texts,
                                             const std::string& what);
// kSweep -> `points` constants lo + k (hi - lo) / (points - 1); any other kind -> itself.
// points >= 2 and 0 < lo < hi (vsl::InputError naming points_key / the bounds otherwise).
std::vector<ControllerSpec> ExpandSweep(const ControllerSpec& spec, double lo, double hi,
                                        int points, const std::string& points_key);
// A constant outside [lo, hi] is refused (vsl::InputError naming the bound's key): the
// action bounds clip a constant silently otherwise (a policy never leaves them).
void CheckConstantInBounds(const ControllerSpec& spec, double lo, double hi,
                           const std::string& bounds_key);
// "constant:" + the shortest exact form of r.
std::string ConstantName(double rho_b);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_CONTROLLER_H_
