// The controller registry: the one spelling of "what sets the AVs' targets", shared by
// `vsl evaluate` (the RL env), `vsl plan` and `vsl microsim`:
//   none          no control: the AVs drive as the traffic (humans) do; nothing is planned
//   constant:<r>  the pipeline with a constant rho_b = r veh/m (in the policy's units)
//   constant:off  the pipeline with no buffer at any site (issue 26): the target is the
//                 smoothed TSE (rho_b = 0, buffer_design.h kOff); in the RL env the top of
//                 an action range that includes "off" ([action] off_band_veh_per_m)
//   sweep         constants on an even grid over the action bounds (expands to constant:*),
//                 and constant:off where the action range includes "off"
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
  double rho_b = 0.0;  // kConstant, veh/m (0: constant:off)
  std::string name;    // as printed: "none", "constant:0.26", "sweep", "policy", "mpc"
  // The name in file and HDF5 group names ("constant_0.26").
  std::string tag() const;
  bool plans() const { return kind != ControllerKind::kNone; }
  bool needs_policy() const { return kind == ControllerKind::kPolicy; }
  bool off() const { return kind == ControllerKind::kConstant && rho_b == 0.0; }
  TargetMode target_mode() const {
    return kind == ControllerKind::kMpc ? TargetMode::kMpc : TargetMode::kDesign;
  }
};

// Parses one token; vsl::InputError "<what>: unknown controller '<text>' (expected ...)"
// naming the token (exit 2) otherwise. constant:<r> needs a finite r > 0; constant:off is
// rho_b = 0.
ControllerSpec ParseController(const std::string& text, const std::string& what);
// Several tokens; a name given twice is an error naming it.
std::vector<ControllerSpec> ParseControllers(const std::vector<std::string>& texts,
                                             const std::string& what);
// kSweep -> `points` constants lo + k (hi - lo) / (points - 1); any other kind -> itself.
// points >= 2 and 0 < lo < hi (vsl::InputError naming points_key / the bounds otherwise).
// with_off (the action range includes "off") appends constant:off.
std::vector<ControllerSpec> ExpandSweep(const ControllerSpec& spec, double lo, double hi,
                                        int points, const std::string& points_key,
                                        bool with_off = false);
// A constant outside [lo, hi] is refused (vsl::InputError naming the bound's key): the
// action bounds clip a constant silently otherwise (a policy never leaves them).
void CheckConstantInBounds(const ControllerSpec& spec, double lo, double hi,
                           const std::string& bounds_key);
inline constexpr char kConstantOffName[] = "constant:off";
// "constant:" + the shortest exact form of r (constant:off for r = 0).
std::string ConstantName(double rho_b);

}  // namespace vsl::control

#endif  // VSL_SRC_CONTROL_CONTROLLER_H_
